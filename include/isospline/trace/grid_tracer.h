// The reference traversals behind the Tracer interface (`--accel dda | march`, grid_traversal.h):
// no BVH; every ray walks the cells of each implicit surface's active-cell mask in index space.
// Meshes are not traced here: pair this tracer with an EmbreeTracer over the meshes
// (ClosestHitTracer).
#pragma once

#include <memory>
#include <vector>

#include "isospline/core/math.h"
#include "isospline/field/cell_bounds.h"
#include "isospline/field/spline_field.h"
#include "isospline/trace/grid_traversal.h"
#include "isospline/trace/tracer.h"

namespace isospline {

enum class GridTraversal {
  Dda,   // cell by cell, the same clip and certified root finder as the Embree callback
  March  // half-voxel steps and bisection, as Open VKL: the naive baseline
};

class GridTracer final : public Tracer {
 public:
  // `field` and `bounds` must outlive the tracer. Mesh surfaces are skipped.
  GridTracer(GridTraversal traversal, const SplineField& field, const CellBounds& bounds,
             const std::vector<TraceSurface>& surfaces);

  TraceHit intersect(const Ray& ray, double tnear, double tfar, TraceScratch& scratch) const override;
  bool occluded(const Ray& ray, double tfar, TraceScratch& scratch) const override;
  const std::vector<SurfaceBuild>& surfaceBuilds() const override { return builds_; }
  uint64_t accelerationBytes() const override { return 0; }

 private:
  GridTraversal traversal_;
  SplineCellField cells_;
  Affine indexFromWorld_;
  std::vector<SurfaceBuild> builds_;
  std::vector<std::unique_ptr<ActiveCellMask>> masks_;  // per surface; null for meshes and empty ones
};

}  // namespace isospline
