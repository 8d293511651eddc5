// The two reference traversals that do not use Embree (`--accel dda|march`):
//  - dda:   a 3-D DDA (Amanatides & Woo 1987) over the cells along an index-space ray, testing only
//           cells active for the isovalue with the same clip + certified root finder as the Embree
//           callback (firstCrossingInCellBox), so both give the same hits;
//  - march: fixed half-voxel steps of the field value and at most 10 bisections, as Open VKL does:
//           the naive baseline, which misses crossing pairs closer than a step.
// Rays are in index space (o + t d, t preserved from world space when d is not renormalised).
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <vector>

#include "isospline/core/math.h"
#include "isospline/trace/root_find.h"
#include "isospline/volume/volume.h"

namespace isospline {

class SplineField;
class CellBounds;

// What the reference traversals need of a field: per-cell Bezier patches (dda) and point values
// (march), in index space. Cells are the unit boxes [i, i+1] x [j, j+1] x [k, k+1].
class CellField {
 public:
  virtual ~CellField() = default;
  // Cells per axis (samples - 1).
  virtual Dims cellDims() const = 0;
  virtual std::array<float, 64> cellBezier(int64_t i, int64_t j, int64_t k) const = 0;
  // The field at a point of [0, cellDims]^3.
  virtual double value(const Vec3& p) const = 0;
};

// The SplineField as a CellField (keeps a reference: the field must outlive it).
class SplineCellField final : public CellField {
 public:
  explicit SplineCellField(const SplineField& field) : field_(&field) {}
  Dims cellDims() const override;
  std::array<float, 64> cellBezier(int64_t i, int64_t j, int64_t k) const override;
  double value(const Vec3& p) const override;

 private:
  const SplineField* field_;
};

// One bit per cell: is the isovalue inside the cell's Bezier range
// (docs/conventions.md, "Per-cell bounds").
class ActiveCellMask {
 public:
  ActiveCellMask() = default;
  // From the ids CellBounds::activeCells(iso) returns (linear id i + cx (j + cy k)).
  ActiveCellMask(const Dims& cellDims, const std::vector<uint32_t>& activeIds, double iso);
  // With the inactive cells' signs (inactiveSign); `activeIds` = bounds.activeCells(iso), for
  // callers that already hold them.
  ActiveCellMask(const CellBounds& bounds, const std::vector<uint32_t>& activeIds, double iso);
  ActiveCellMask(const CellBounds& bounds, double iso);
  // Computes each cell's Bezier min/max itself (for fields without CellBounds; serial).
  static ActiveCellMask fromPatches(const CellField& field, double iso);

  bool active(int64_t i, int64_t j, int64_t k) const {
    const uint64_t id = static_cast<uint64_t>(i + cellDims_[0] * (j + cellDims_[1] * k));
    return (bits_[id >> 6] >> (id & 63)) & 1u;
  }
  // For an inactive cell, the sign of f - iso throughout it (+1 above, -1 below): known when the
  // mask was built from ranges (CellBounds, fromPatches); 0 for active cells or when unknown.
  int inactiveSign(int64_t i, int64_t j, int64_t k) const {
    if (above_.empty()) return 0;
    const uint64_t id = static_cast<uint64_t>(i + cellDims_[0] * (j + cellDims_[1] * k));
    if ((bits_[id >> 6] >> (id & 63)) & 1u) return 0;
    return ((above_[id >> 6] >> (id & 63)) & 1u) ? 1 : -1;
  }
  bool hasSigns() const { return !above_.empty(); }
  const Dims& cellDims() const { return cellDims_; }
  double iso() const { return iso_; }
  uint64_t activeCount() const { return activeCount_; }

 private:
  void set(uint64_t id);
  void setAbove(uint64_t id) { above_[id >> 6] |= uint64_t(1) << (id & 63); }
  Dims cellDims_{0, 0, 0};
  std::vector<uint64_t> bits_;
  std::vector<uint64_t> above_;  // inactive cells whose range lies above iso
  uint64_t activeCount_ = 0;
  double iso_ = 0;
};

// The first hit of a traversal: ray parameter, the cell that produced it, the index-space point.
struct GridHit {
  double t = 0;
  std::array<int64_t, 3> cell{-1, -1, -1};
  Vec3 point;
};

struct TraversalStats {
  uint64_t rays = 0;
  uint64_t cellsVisited = 0;    // dda: cells stepped through (active or not)
  uint64_t cellsTested = 0;     // dda: active cells handed to the root finder
  uint64_t samples = 0;         // march: field evaluations, bisections included
  uint64_t samplesSkipped = 0;  // march: samples in inactive cells, signed from the mask
  RootStats roots;              // dda: the root finder's counters
};

// First crossing of mask.iso() along o + t d with t in [tmin, tmax], by DDA over the cells. A ray
// lying exactly in a cell face (a zero direction component at an integer coordinate) also tests
// the cells on the face's other side, as the Embree path does (clipToBox includes faces), and
// keeps the smallest root: no hole opens along faces, edges or corners.
std::optional<GridHit> intersectDda(const CellField& field, const ActiveCellMask& mask,
                                    const Vec3& o, const Vec3& d, double tmin, double tmax,
                                    TraversalStats& stats);
// Any crossing in [tmin, tmax] (stops at the first cell with a root, not the nearest).
bool occludedDda(const CellField& field, const ActiveCellMask& mask, const Vec3& o, const Vec3& d,
                 double tmin, double tmax, TraversalStats& stats);

struct MarchOptions {
  double stepVoxels = 0.5;  // Open VKL's default step: half a voxel
  int maxBisections = 10;   // Open VKL refines a bracketed crossing by at most 10 bisections
};

// The naive baseline: samples f at tEnter + n * step (index units) inside the grid box and
// [tmin, tmax]; the first sign change of f - iso between two samples is refined by bisection.
// The mask overloads skip the evaluation at samples inside inactive cells, whose sign they know
// (as Open VKL skips empty macrocells): the same samples, signs and hits, without the cost.
std::optional<GridHit> intersectMarch(const CellField& field, double iso, const Vec3& o,
                                      const Vec3& d, double tmin, double tmax,
                                      TraversalStats& stats, const MarchOptions& options = {});
bool occludedMarch(const CellField& field, double iso, const Vec3& o, const Vec3& d, double tmin,
                   double tmax, TraversalStats& stats, const MarchOptions& options = {});
std::optional<GridHit> intersectMarch(const CellField& field, const ActiveCellMask& mask,
                                      const Vec3& o, const Vec3& d, double tmin, double tmax,
                                      TraversalStats& stats, const MarchOptions& options = {});
bool occludedMarch(const CellField& field, const ActiveCellMask& mask, const Vec3& o, const Vec3& d,
                   double tmin, double tmax, TraversalStats& stats,
                   const MarchOptions& options = {});

}  // namespace isospline
