// Marching cubes on the spline field resampled `refine` times per voxel edge, slab by slab (one
// coarse z layer per slab) and only inside the coarse cells whose Bezier range (CellBounds, the
// renderer's active-cell test) holds the isovalue: a refined cell inside an inactive coarse cell
// cannot cross the surface, because the Bezier control points bound the patch on the closed
// cell. Separate from marching_cubes.cpp so that the samples path links without the spline field.
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <span>

#include "isospline/field/cell_bounds.h"
#include "isospline/core/error.h"
#include "isospline/mesh/marching_cubes.h"
#include "marching_cubes_engine.h"

namespace isospline::mc {
namespace {

// Root-solve tolerances for --snap along an edge of the refined grid (t in [0, 1] of the edge).
constexpr double kSnapParameterTolerance = 1e-10;
constexpr int kSnapMaxIterations = 60;

class FieldSource {
 public:
  FieldSource(const SplineField& field, double iso, const MeshOptions& options)
      : field_(field), iso_(iso), refine_(options.refine), snap_(options.snap) {
    const Dims& n = field.dims();
    cells_ = {n[0] - 1, n[1] - 1, n[2] - 1};
    gx_ = cells_[0] * refine_ + 1;
    gy_ = cells_[1] * refine_ + 1;
  }

  int64_t gx() const { return gx_; }
  int64_t gy() const { return gy_; }

  // Takes the active coarse cells of layer k (`ids`: their CellBounds ids, ascending, all in that
  // layer) and prepares the value planes; false when none.
  bool beginLayer(int64_t k, std::span<const uint32_t> ids) {
    active_.clear();
    const int64_t first = k * cells_[0] * cells_[1];
    for (const uint32_t id : ids) {
      const int64_t inLayer = int64_t(id) - first;
      active_.push_back({inLayer % cells_[0], inLayer / cells_[0]});
    }
    if (active_.empty()) return false;
    const std::size_t planeSize = std::size_t(gx_ * gy_);
    for (int s = 0; s < 2; ++s) {
      if (values_[s].size() != planeSize) {
        values_[s].assign(planeSize, 0.0);
        stamps_[s].assign(planeSize, 0);
        generation_[s] = 0;
      }
    }
    return true;
  }

  // Values at the refined points of plane z inside the closed boxes of the active cells.
  const double* plane(int64_t z) {
    const int slot = int(z & 1);
    std::vector<double>& values = values_[slot];
    std::vector<uint32_t>& stamps = stamps_[slot];
    if (++generation_[slot] == 0) {  // wrapped: forget every stamp
      std::fill(stamps.begin(), stamps.end(), 0);
      generation_[slot] = 1;
    }
    const uint32_t generation = generation_[slot];
    const double pz = double(z) / refine_;
    for (const auto& [ci, cj] : active_)
      for (int64_t y = cj * refine_; y <= (cj + 1) * refine_; ++y)
        for (int64_t x = ci * refine_; x <= (ci + 1) * refine_; ++x) {
          const std::size_t at = std::size_t(x + gx_ * y);
          if (stamps[at] == generation) continue;
          stamps[at] = generation;
          values[at] = field_.value({double(x) / refine_, double(y) / refine_, pz});
        }
    return values.data();
  }

  template <class F>
  void forEachCell(int64_t, F&& f) const {
    for (const auto& [ci, cj] : active_)
      for (int64_t y = cj * refine_; y < (cj + 1) * refine_; ++y)
        for (int64_t x = ci * refine_; x < (ci + 1) * refine_; ++x) f(x, y);
  }

  IndexVertex vertex(int64_t x, int64_t y, int64_t z, int axis, double v0, double v1) const {
    const Vec3 p0 = Vec3{double(x), double(y), double(z)} / refine_;
    Vec3 step;
    step[axis] = 1.0 / refine_;
    double t = (iso_ - v0) / (v1 - v0);
    if (snap_) t = snapAlongEdge(p0, step, v0, v1, t);
    const Vec3 p = p0 + step * t;
    return {p, -field_.sample(p).gradient};
  }

  // Loop centroids (rare, see marching_cubes_engine.h) move onto the surface with --snap.
  IndexVertex refineCentre(const Vec3& centre) const {
    Vec3 p = centre;
    if (snap_) {
      // Newton projection along the gradient, a few steps, kept within a refined cell.
      const Vec3 start = p;
      for (int it = 0; it < 8; ++it) {
        const FieldSample s = field_.sample(p);
        const double g2 = dot(s.gradient, s.gradient);
        if (!(g2 > 0)) break;
        const Vec3 next = p - s.gradient * ((s.value - iso_) / g2);
        if (length(next - start) > 1.0 / refine_ || !field_.contains(next)) break;
        p = next;
      }
    }
    return {p, -field_.sample(p).gradient};
  }

 private:
  // Bracketed Newton-bisection on g(t) = f(p0 + t step) - iso over [0, 1], where g changes sign.
  double snapAlongEdge(const Vec3& p0, const Vec3& step, double v0, double v1, double t) const {
    double a = 0, b = 1;
    const bool risingInside = v1 > v0;  // g(b) > 0 side
    for (int it = 0; it < kSnapMaxIterations && b - a > kSnapParameterTolerance; ++it) {
      const FieldSample s = field_.sample(p0 + step * t);
      const double g = s.value - iso_;
      if (g == 0) return t;
      if ((g > 0) == risingInside) b = t; else a = t;
      const double dg = dot(s.gradient, step);
      double next = dg != 0 ? t - g / dg : 0.5 * (a + b);
      if (!(next > a && next < b)) next = 0.5 * (a + b);  // Newton left the bracket: bisect
      if (std::abs(next - t) < kSnapParameterTolerance) return next;
      t = next;
    }
    return t;
  }

  const SplineField& field_;
  double iso_;
  int64_t refine_;
  bool snap_;
  Dims cells_{};
  int64_t gx_ = 0, gy_ = 0;
  std::vector<std::array<int64_t, 2>> active_;
  std::vector<double> values_[2];
  std::vector<uint32_t> stamps_[2];
  uint32_t generation_[2] = {0, 0};
};

}  // namespace
}  // namespace isospline::mc

namespace isospline {

namespace {

void checkOptions(double iso, const MeshOptions& options) {
  if (!std::isfinite(iso)) throw Error("--iso", "isovalue must be finite");
  if (options.refine < 1 || options.refine > kMaxMeshRefine)
    throw Error("--refine", "must be between 1 and " + std::to_string(kMaxMeshRefine) + ", got " +
                                std::to_string(options.refine));
}

}  // namespace

TriangleMesh marchingCubesField(const SplineField& field, const CellBounds& bounds, double iso,
                                const MeshOptions& options) {
  checkOptions(iso, options);
  const Dims& n = field.dims();
  if (n[0] < 2 || n[1] < 2 || n[2] < 2) return {};
  const Dims& cells = bounds.cellDims();
  if (cells[0] != n[0] - 1 || cells[1] != n[1] - 1 || cells[2] != n[2] - 1)
    throw Error("marchingCubesField", "the cell bounds belong to a field of other dimensions");
  const int64_t layers = n[2] - 1;
  // Ids i + cx (j + cy k), ascending: layer k's active cells are the run of ids in
  // [k cx cy, (k + 1) cx cy), ordered by j, then i.
  const std::vector<uint32_t> active = bounds.activeCells(iso);
  const int64_t layerCells = cells[0] * cells[1];
  std::vector<mc::SlabOutput> slabs(static_cast<std::size_t>(layers));
  tbb::enumerable_thread_specific<mc::SweepScratch> scratch;
  tbb::enumerable_thread_specific<std::unique_ptr<mc::FieldSource>> sources;
  const mc::WorldMap map(field.worldFromIndex(), field.worldGradientFromIndexGradient());
  tbb::parallel_for(int64_t(0), layers, [&](int64_t k) {
    const auto begin = std::lower_bound(active.begin(), active.end(), uint64_t(k * layerCells),
                                        [](uint32_t id, uint64_t v) { return id < v; });
    const auto end = std::lower_bound(begin, active.end(), uint64_t((k + 1) * layerCells),
                                      [](uint32_t id, uint64_t v) { return id < v; });
    auto& source = sources.local();
    if (!source) source = std::make_unique<mc::FieldSource>(field, iso, options);
    if (!source->beginLayer(k, std::span<const uint32_t>(begin, end))) return;
    mc::sweepSlab(*source, source->gx(), source->gy(), k * options.refine, (k + 1) * options.refine, iso,
                  k == 0, k + 1 == layers, map, scratch.local(), slabs[std::size_t(k)]);
  });
  return mc::assembleSlabs(slabs);
}

TriangleMesh marchingCubesField(const SplineField& field, double iso, const MeshOptions& options) {
  checkOptions(iso, options);  // before the bounds' cost
  return marchingCubesField(field, CellBounds(field), iso, options);
}

}  // namespace isospline
