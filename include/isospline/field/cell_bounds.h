// Per-cell value bounds of the reconstructed field (docs/conventions.md, "Per-cell bounds"): the
// min/max of the 64 Bezier control points of each cell's patch (tight), and of its 4x4x4
// coefficients (looser). Isovalue-independent; the active cells for one isovalue are selected from
// it.
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

#include "isospline/field/spline_field.h"

namespace isospline {

struct ValueRange {
  float lo = 0, hi = 0;
  bool contains(double v) const { return lo <= v && v <= hi; }
};

class CellBounds {
 public:
  // Computes the Bezier range of every cell, in parallel.
  explicit CellBounds(const SplineField& field);

  // Cells per axis: n - 1.
  const Dims& cellDims() const { return cellDims_; }
  uint64_t cellCount() const { return uint64_t(cellDims_[0]) * cellDims_[1] * cellDims_[2]; }
  // Linear cell id: i + cx * (j + cy * k), the Embree primitive id.
  uint32_t cellId(int64_t i, int64_t j, int64_t k) const {
    return static_cast<uint32_t>(i + cellDims_[0] * (j + cellDims_[1] * k));
  }
  std::array<int64_t, 3> cellIndex(uint32_t id) const {
    const int64_t i = id % cellDims_[0];
    const int64_t rest = id / cellDims_[0];
    return {i, rest % cellDims_[1], rest / cellDims_[1]};
  }

  ValueRange bezierRange(int64_t i, int64_t j, int64_t k) const;
  // The looser bound from the 4x4x4 B-spline coefficients (computed on demand, not stored).
  ValueRange coefficientRange(int64_t i, int64_t j, int64_t k) const;

  // Ids of the cells whose Bezier range contains `iso`, ascending; parallel.
  std::vector<uint32_t> activeCells(double iso) const;

  // 4 bytes per cell: the range is stored as two 16-bit steps of (max - min) / 65535 over the
  // field's overall Bezier range, rounded outwards, so it still contains the exact range and is
  // at most one step wider at each end (memory: design goal <= 12 bytes per voxel in all).
  std::size_t memoryBytes() const;

  // The step of the quantisation grid: a stored bound is the coefficients' minimum plus an
  // integer multiple of this, rounded outwards to float.
  double rangeStep() const { return rangeStep_; }

 private:
  struct QuantizedRange {
    uint16_t lo, hi;
  };
  const SplineField* field_;
  Dims cellDims_{0, 0, 0};
  double rangeMin_ = 0, rangeStep_ = 1;
  std::vector<QuantizedRange> ranges_;
};

}  // namespace isospline
