// Per-cell value bounds of the reconstructed field (docs/reconstruction.md, "Per-cell bounds"): the
// min/max of the 64 Bezier control points of each cell's patch (tight), and of its 4x4x4
// coefficients (looser). Isovalue-independent; the active cells for one isovalue are selected
// from it.
//
// Lazy and hierarchical, so setup costs what the surface costs, not what the volume costs: the
// constructor makes one streaming pass that bounds each macrocell of 4^3 cells by the min/max of
// the B-spline coefficients over its support (the convex-hull property: every patch of the
// macrocell is a convex combination of those coefficients). The exact per-cell Bezier bounds are
// computed only for the macrocells an isovalue can reach, when activeCells (or bezierRange) first
// needs them, and kept for later isovalues. Certification is unchanged: a macrocell whose
// coefficient range excludes the isovalue holds no cell whose Bezier range includes it.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <utility>
#include <vector>

#include "isospline/field/spline_field.h"

namespace isospline {

struct ValueRange {
  float lo = 0, hi = 0;
  bool contains(double v) const { return lo <= v && v <= hi; }
};

// What one activeCells call did with the macrocells, for the stats.
struct CellSelectionStats {
  uint64_t candidateMacrocells = 0;  // macrocells whose coefficient range holds the isovalue
  uint64_t computedMacrocells = 0;   // of those, the ones whose per-cell bounds were computed now
  uint64_t reusedMacrocells = 0;     // of those, the ones an earlier call had computed
  double seconds = 0;                // the call's time, per-cell bounds included
};

class CellBounds {
 public:
  // Edge of a macrocell, in cells. 4 rather than 8: on the 512 x 512 x 896 CT the candidates of
  // the bone isovalue fall from 10.6 M cells in 8^3 macrocells to 6.8 M in 4^3 ones, and the
  // bounds stage from ~2.2 s to ~1.3 s (the macrocell pass costs more, the per-cell pass less).
  static constexpr int kMacrocellCells = 4;

  // The macrocell ranges, in parallel. Per-cell bounds are computed later, on demand.
  explicit CellBounds(const SplineField& field);
  ~CellBounds();
  CellBounds(const CellBounds&) = delete;
  CellBounds& operator=(const CellBounds&) = delete;

  // Cells per axis: n - 1.
  const Dims& cellDims() const { return cellDims_; }
  uint64_t cellCount() const { return uint64_t(cellDims_[0]) * cellDims_[1] * cellDims_[2]; }
  // Linear cell id (linearCellId): i + cx * (j + cy * k), the Embree primitive id.
  uint32_t cellId(int64_t i, int64_t j, int64_t k) const { return linearCellId(cellDims_, i, j, k); }
  std::array<int64_t, 3> cellIndex(uint32_t id) const {
    // In 32 bits (ids are, and so are the dimensions): the divisions cost a third of 64-bit ones,
    // and the clip and the callbacks run this per cell.
    const auto cx = static_cast<uint32_t>(cellDims_[0]), cy = static_cast<uint32_t>(cellDims_[1]);
    const uint32_t rest = id / cx;
    return {int64_t(id - rest * cx), int64_t(rest % cy), int64_t(rest / cy)};
  }

  // The cell's Bezier range (computes its macrocell's bounds if no call has yet).
  ValueRange bezierRange(int64_t i, int64_t j, int64_t k) const;
  // A bound that contains bezierRange without computing anything: the cell's Bezier range where
  // its macrocell is computed, else the macrocell's coefficient range.
  ValueRange conservativeRange(int64_t i, int64_t j, int64_t k) const;
  // The coefficient range of macrocell (mi, mj, mk) (0 <= mi < macrocellDims()[0], ...): it holds
  // every value of the field on the closed boxes of the macrocell's cells. Computed by the
  // constructor, so this computes nothing.
  ValueRange macrocellRange(int64_t mi, int64_t mj, int64_t mk) const {
    return toFloat(macroRanges_[std::size_t(mi + macroDims_[0] * (mj + macroDims_[1] * mk))]);
  }
  // The looser bound from the 4x4x4 B-spline coefficients (computed on demand, not stored).
  ValueRange coefficientRange(int64_t i, int64_t j, int64_t k) const;

  // Ids of the cells whose Bezier range contains `iso`, ascending; parallel. Computes the
  // per-cell bounds of the candidate macrocells that no earlier call computed.
  std::vector<uint32_t> activeCells(double iso, CellSelectionStats* stats = nullptr) const;
  // The same cells grouped by macrocell, without activeCells' global sort: macrocells ascending,
  // each one's cells in ascending id. `macrocellStarts` receives where each macrocell that holds
  // active cells begins, then the end (size + 1 entries, first 0).
  std::vector<uint32_t> activeCellsByMacrocell(double iso, std::vector<uint32_t>& macrocellStarts,
                                               CellSelectionStats* stats = nullptr) const;

  // Bytes held now: 4 per cell of every computed macrocell (two 16-bit steps of
  // (max - min) / 65535 over the field's coefficient range, rounded outwards, so a stored range
  // contains the exact one and is at most one step wider at each end), plus 4 per macrocell.
  std::size_t memoryBytes() const;
  // Macrocells per axis, and how many have their per-cell bounds computed.
  const Dims& macrocellDims() const { return macroDims_; }
  uint64_t computedMacrocells() const { return computedCount_.load(std::memory_order_relaxed); }

  // The step of the quantisation grid: a stored bound is the coefficients' minimum plus an
  // integer multiple of this, rounded outwards to float.
  double rangeStep() const { return rangeStep_; }
  // The smallest and largest coefficient in any cell's support: by the convex-hull property the
  // field's values lie between them.
  ValueRange coefficientExtent() const { return coefficientExtent_; }

  // A range on the quantisation grid: steps lo and hi.
  struct QuantizedRange {
    uint16_t lo, hi;
    bool operator==(const QuantizedRange&) const = default;
  };
  // The grid steps of [lo, hi], rounded outwards: lo the largest step at or below it, hi the
  // smallest at or above (the whole grid for a non-finite range).
  QuantizedRange quantize(double lo, double hi) const;
  // quantize(lo[q], hi[q]) into out[q], q < n: 4 at a time by AVX2 where the CPU has it, else
  // one by one; the same results (tested), as every computed macrocell's cells go through it.
  void quantizeRanges(const double* lo, const double* hi, std::size_t n, QuantizedRange* out) const;

 private:
  static constexpr int kMacrocellSize = kMacrocellCells * kMacrocellCells * kMacrocellCells;

  uint64_t macrocellOf(int64_t i, int64_t j, int64_t k) const;
  // The cells of macrocell m: [lo, hi) per axis (the last macrocell of an axis may be partial).
  struct CellBox {
    std::array<int64_t, 3> lo, hi;
  };
  CellBox cellsOf(uint64_t m) const;
  std::size_t slotOf(int64_t i, int64_t j, int64_t k) const;  // in ranges_
  ValueRange toFloat(QuantizedRange q) const;
  // Computes the per-cell bounds of macrocell `m` into its block (no locking: see ensure*).
  void computeMacrocell(uint64_t m) const;
  // Requests macrocell m's support coefficients into the cache (computeMacrocell reads them next).
  void prefetchSupport(uint64_t m) const;
  // Computes every listed macrocell not yet done, in parallel; returns how many it computed.
  uint64_t ensureMacrocells(const std::vector<uint64_t>& macrocells) const;

  const SplineField* field_;
  Dims cellDims_{0, 0, 0};
  Dims macroDims_{0, 0, 0};
  double rangeStep_ = 1;
  double inverseStep_ = 1;  // 1 / rangeStep_, for quantize's first estimate
  ValueRange coefficientExtent_{0, 0};  // the grid's origin is its lo
  std::vector<QuantizedRange> macroRanges_;  // per macrocell: its coefficient range, quantised
  // Per-cell ranges, a block of kMacrocellSize per macrocell (local index a + 8 (b + 8 c)), so a
  // macrocell's cells share pages. Allocated uninitialised: the pages of macrocells that are never
  // computed are never touched, and cost no memory.
  std::unique_ptr<QuantizedRange[]> ranges_;
  mutable std::unique_ptr<std::atomic<uint8_t>[]> computed_;  // per macrocell: 1 once its block is written
  mutable std::atomic<uint64_t> computedCount_{0};
  mutable std::mutex computeMutex_;  // one computation pass at a time
};

}  // namespace isospline
