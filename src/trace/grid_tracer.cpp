#include "isospline/trace/grid_tracer.h"

#include <algorithm>

namespace isospline {

namespace {

// A traversal's counters in the renderer's terms.
void count(const TraversalStats& stats, TraceCounters& counters) {
  counters.callbacks += stats.cellsTested;  // the DDA's per-cell visits
  counters.rootIterations += stats.roots.iterations + stats.samples;
}

}  // namespace

GridTracer::GridTracer(GridTraversal traversal, const SplineField& field, const CellBounds& bounds,
                       const std::vector<TraceSurface>& surfaces)
    : traversal_(traversal), cells_(field), indexFromWorld_(field.indexFromWorld()), builds_(surfaces.size()),
      masks_(surfaces.size()) {
  for (std::size_t s = 0; s < surfaces.size(); ++s) {
    if (surfaces[s].isMesh()) continue;
    const std::vector<uint32_t> cells = bounds.activeCells(surfaces[s].iso, &builds_[s].selection);
    // No clip and no BVH: the traversal walks every candidate cell itself.
    builds_[s].candidateCells = builds_[s].primitives = cells.size();
    if (cells.empty()) continue;
    // With the inactive cells' signs, so the march skips evaluating f there (its masked
    // overloads: the same samples and hits, as Open VKL skips empty macrocells).
    masks_[s] = std::make_unique<ActiveCellMask>(bounds, cells, surfaces[s].iso);
  }
}

TraceHit GridTracer::intersect(const Ray& ray, double tnear, double tfar, TraceScratch& scratch) const {
  // The same index-space ray the instance gives the Embree callbacks, in double: t stays world
  // distance.
  const Vec3 o = indexFromWorld_.point(ray.origin), d = indexFromWorld_.vector(ray.direction);
  tnear = std::max(0.0, tnear);
  TraceHit hit;
  for (std::size_t s = 0; s < masks_.size(); ++s) {
    if (!masks_[s]) continue;
    TraversalStats stats;
    const std::optional<GridHit> g = traversal_ == GridTraversal::Dda
                                         ? intersectDda(cells_, *masks_[s], o, d, tnear, tfar, stats)
                                         : intersectMarch(cells_, *masks_[s], o, d, tnear, tfar, stats);
    count(stats, scratch.counters);
    if (g && g->t <= tfar) {
      ++scratch.counters.roots;
      tfar = g->t;
      hit = TraceHit{};
      hit.t = g->t;
      hit.surface = int(s);
      hit.cell = g->cell;
    }
  }
  return hit;
}

bool GridTracer::occluded(const Ray& ray, double tfar, TraceScratch& scratch) const {
  const Vec3 o = indexFromWorld_.point(ray.origin), d = indexFromWorld_.vector(ray.direction);
  for (const auto& mask : masks_) {
    if (!mask) continue;
    TraversalStats stats;
    const bool blocked = traversal_ == GridTraversal::Dda ? occludedDda(cells_, *mask, o, d, 0.0, tfar, stats)
                                                          : occludedMarch(cells_, *mask, o, d, 0.0, tfar, stats);
    count(stats, scratch.counters);
    if (blocked) return true;
  }
  return false;
}

}  // namespace isospline
