// A small per-thread cache of cell patches (64 Bezier control points, SplineField::cellBezier) for
// the intersect callbacks. Neighbouring rays of a tile cross mostly the same cells, and a
// callback's first step is converting the cell's 4x4x4 coefficients to Bezier form (~15% of a
// render's time when done for every visit); keeping the last few hundred conversions turns most
// visits into a lookup. The patch depends on the cell only (not the isovalue), so surfaces of one
// field share entries. A pure function of its key: the image is the same with or without it.
#pragma once

#include <array>
#include <cstdint>
#include <memory>

#include "isospline/field/spline_field.h"

namespace isospline {

class PatchCache {
 public:
  // Direct mapped; 512 entries of 272 bytes (~136 KiB per thread: stays in L2).
  static constexpr unsigned kEntries = 512;

  PatchCache() : entries_(std::make_unique<Entry[]>(kEntries)) {}

  // The patch of cell (i, j, k) of `field`, whose linear cell id is `cellId`. The reference stays
  // valid, and its points unchanged, until a lookup of another cell that maps to the same slot.
  const std::array<float, 64>& patch(const SplineField& field, uint32_t cellId, int64_t i, int64_t j, int64_t k) {
    // Fibonacci hashing spreads cells that are a row or a slice apart over the slots.
    Entry& e = entries_[(cellId * 2654435769u) >> (32 - kSlotBits)];
    if (e.field != &field || e.cellId != cellId) {
      e.points = field.cellBezier(i, j, k);
      e.field = &field;
      e.cellId = cellId;
    }
    return e.points;
  }
  // The same, the id computed from the field's cell grid (cellGridDims and linearCellId, as
  // CellBounds numbers cells): for a caller that knows the cell by its index only (the normal of a hit).
  const std::array<float, 64>& patch(const SplineField& field, int64_t i, int64_t j, int64_t k) {
    return patch(field, linearCellId(cellGridDims(field.dims()), i, j, k), i, j, k);
  }

 private:
  static constexpr unsigned kSlotBits = 9;
  static_assert(kEntries == 1u << kSlotBits);
  struct Entry {
    const SplineField* field = nullptr;
    uint32_t cellId = 0;
    std::array<float, 64> points;
  };
  std::unique_ptr<Entry[]> entries_;
};

}  // namespace isospline
