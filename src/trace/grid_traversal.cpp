// Reference traversals without Embree: DDA over active cells with the certified root finder, and
// Open VKL-style fixed-step marching (include/isospline/trace/grid_traversal.h, docs/root_finding.md).
#include "isospline/trace/grid_traversal.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace isospline {

ActiveCellMask::ActiveCellMask(const Dims& cellDims, const std::vector<uint32_t>& activeIds,
                               double iso)
    : cellDims_(cellDims), iso_(iso) {
  const uint64_t cells = uint64_t(cellDims[0]) * uint64_t(cellDims[1]) * uint64_t(cellDims[2]);
  bits_.assign((cells + 63) / 64, 0);
  for (uint32_t id : activeIds)
    if (id < cells) set(id);
}

void ActiveCellMask::set(uint64_t id) {
  const uint64_t bit = uint64_t(1) << (id & 63);
  if (!(bits_[id >> 6] & bit)) ++activeCount_;
  bits_[id >> 6] |= bit;
}

ActiveCellMask ActiveCellMask::fromPatches(const CellField& field, double iso) {
  const Dims dims = field.cellDims();
  ActiveCellMask mask(dims, {}, iso);
  mask.above_.assign(mask.bits_.size(), 0);
  uint64_t id = 0;
  for (int64_t k = 0; k < dims[2]; ++k)
    for (int64_t j = 0; j < dims[1]; ++j)
      for (int64_t i = 0; i < dims[0]; ++i, ++id) {
        const auto p = field.cellBezier(i, j, k);
        const auto [lo, hi] = std::minmax_element(p.begin(), p.end());
        if (*lo <= iso && iso <= *hi)
          mask.set(id);
        else if (*lo > iso)
          mask.setAbove(id);
      }
  return mask;
}

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
// Relative distance to a face below which the computed entry point may lie on the wrong side of it
// (a few thousand ulp: the entry o + t d carries the rounding of t = (face - o) / d).
constexpr double kFaceSnap = 1e-9;

bool validRay(const Vec3& o, const Vec3& d, double tmin, double tmax) {
  return isFinite(o) && isFinite(d) && !(d == Vec3{0, 0, 0}) && tmin <= tmax && !std::isnan(tmin) &&
         !std::isnan(tmax);
}

// Clips the ray to the grid box [0, cellDims]^3.
bool clipToGrid(const Dims& cells, const Vec3& o, const Vec3& d, double& t0, double& t1) {
  if (cells[0] <= 0 || cells[1] <= 0 || cells[2] <= 0) return false;
  return clipToBox(o, d, {0, 0, 0}, {double(cells[0]), double(cells[1]), double(cells[2])}, t0, t1);
}

// DDA over the cells along the ray, front to back. For each visited cell, calls
// testCell(i, j, k, tLimit) on it and on its face neighbours across any plane the ray lies in;
// testCell returns a root t <= tLimit or nothing. Keeps the smallest root; after a root, cells
// are visited only while they start at or before it. `firstOnly` stops at the first root found.
struct CellRoot {
  double t;
  std::array<int64_t, 3> cell;
};

template <class TestCell>
std::optional<CellRoot> walkCells(const Dims& cells, const Vec3& o, const Vec3& d, double tmin,
                                  double tmax, TraversalStats& stats, bool firstOnly,
                                  TestCell&& testCell) {
  double tEnter = tmin, tExit = tmax;
  if (!clipToGrid(cells, o, d, tEnter, tExit)) return std::nullopt;

  std::array<int64_t, 3> cell{}, step{};
  std::array<double, 3> tNext{};
  // Axes along which the ray lies exactly in a cell face: the cell below the face is tested too.
  std::array<bool, 3> alsoBelow{};
  const Vec3 entry = o + tEnter * d;
  for (int a = 0; a < 3; ++a) {
    const int64_t last = cells[a] - 1;
    if (d[a] == 0) {
      const double c = std::floor(o[a]);
      cell[a] = std::clamp(static_cast<int64_t>(c), int64_t(0), last);
      // On an interior face plane: test both cells sharing it (floor picks the upper one).
      alsoBelow[a] = o[a] == c && cell[a] == static_cast<int64_t>(c) && cell[a] > 0;
      step[a] = 0;
      tNext[a] = kInf;
      continue;
    }
    // The cell the ray enters: for d < 0 an entry point on a face belongs to the cell below it.
    double c = d[a] > 0 ? std::floor(entry[a]) : std::ceil(entry[a]) - 1;
    // Within rounding of a face, start in the cell behind it: its segment is then empty or tiny
    // and the first step leaves it, whereas starting one too far could skip a root next to the
    // face.
    const double nearest = std::round(entry[a]);
    if (std::abs(entry[a] - nearest) <= kFaceSnap * std::max(1.0, std::abs(nearest)))
      c = d[a] > 0 ? nearest - 1 : nearest;
    cell[a] = std::clamp(static_cast<int64_t>(c), int64_t(0), last);
    step[a] = d[a] > 0 ? 1 : -1;
    // The same expression as clipToBox, so the DDA's cell boundaries meet the cells' clips exactly.
    const double face = double(cell[a] + (d[a] > 0 ? 1 : 0));
    tNext[a] = (face - o[a]) / d[a];
  }

  std::optional<CellRoot> best;
  double tCell = tEnter;
  for (;;) {
    if (best && tCell > best->t) break;
    ++stats.cellsVisited;
    for (int dz = alsoBelow[2] ? -1 : 0; dz <= 0; ++dz)
      for (int dy = alsoBelow[1] ? -1 : 0; dy <= 0; ++dy)
        for (int dx = alsoBelow[0] ? -1 : 0; dx <= 0; ++dx) {
          const std::array<int64_t, 3> c{cell[0] + dx, cell[1] + dy, cell[2] + dz};
          const double limit = best ? std::min(best->t, tExit) : tExit;
          const std::optional<double> t = testCell(c[0], c[1], c[2], limit);
          if (t && (!best || *t < best->t)) {
            best = CellRoot{*t, c};
            if (firstOnly) return best;
          }
        }
    // Step across the nearest face.
    int axis = 0;
    if (tNext[1] < tNext[axis]) axis = 1;
    if (tNext[2] < tNext[axis]) axis = 2;
    if (!(tNext[axis] <= tExit)) break;
    tCell = tNext[axis];
    cell[axis] += step[axis];
    if (cell[axis] < 0 || cell[axis] >= cells[axis]) break;
    tNext[axis] = (double(cell[axis] + (step[axis] > 0 ? 1 : 0)) - o[axis]) / d[axis];
  }
  return best;
}

std::optional<GridHit> ddaImpl(const CellField& field, const ActiveCellMask& mask, const Vec3& o,
                               const Vec3& d, double tmin, double tmax, TraversalStats& stats,
                               bool firstOnly) {
  ++stats.rays;
  if (!validRay(o, d, tmin, tmax)) return std::nullopt;
  const Dims cells = field.cellDims();
  if (mask.cellDims() != cells) return std::nullopt;
  auto testCell = [&](int64_t i, int64_t j, int64_t k, double tLimit) -> std::optional<double> {
    if (!mask.active(i, j, k)) return std::nullopt;
    ++stats.cellsTested;
    const auto bezier = field.cellBezier(i, j, k);
    const Vec3 origin{double(i), double(j), double(k)};
    return firstCrossingInCellBox(bezier, origin, o, d, tmin, tLimit, mask.iso(), stats.roots);
  };
  const auto root = walkCells(cells, o, d, tmin, tmax, stats, firstOnly, testCell);
  if (!root) return std::nullopt;
  return GridHit{root->t, root->cell, o + root->t * d};
}

std::optional<GridHit> marchImpl(const CellField& field, double iso, const ActiveCellMask* mask,
                                 const Vec3& o, const Vec3& d, double tmin, double tmax,
                                 TraversalStats& stats, const MarchOptions& options) {
  ++stats.rays;
  if (!validRay(o, d, tmin, tmax) || !(options.stepVoxels > 0) || std::isnan(iso))
    return std::nullopt;
  const Dims cells = field.cellDims();
  double tEnter = tmin, tExit = tmax;
  if (!clipToGrid(cells, o, d, tEnter, tExit)) return std::nullopt;
  const Vec3 hi{double(cells[0]), double(cells[1]), double(cells[2])};
  if (mask && !(mask->hasSigns() && mask->cellDims() == cells)) mask = nullptr;
  // f - iso, or just its sign (+-1) where the mask knows it: only signs matter below.
  auto f = [&](double t) {
    Vec3 p = o + t * d;
    // Rounding may put the clipped ends a few ulp outside the grid.
    for (int a = 0; a < 3; ++a) p[a] = std::clamp(p[a], 0.0, hi[a]);
    if (mask) {
      std::array<int64_t, 3> c;
      for (int a = 0; a < 3; ++a)
        c[a] = std::min(static_cast<int64_t>(std::floor(p[a])), cells[a] - 1);
      if (const int sign = mask->inactiveSign(c[0], c[1], c[2])) {
        ++stats.samplesSkipped;
        return double(sign);
      }
    }
    ++stats.samples;
    return field.value(p) - iso;
  };
  auto hitAt = [&](double t) {
    GridHit hit;
    hit.t = t;
    hit.point = o + t * d;
    for (int a = 0; a < 3; ++a)
      hit.cell[a] =
          std::clamp(static_cast<int64_t>(std::floor(hit.point[a])), int64_t(0), cells[a] - 1);
    return hit;
  };
  const double dt = options.stepVoxels / length(d);
  // Bounded loop even for absurd tmax: the grid clip caps the number of steps.
  const double steps = std::ceil((tExit - tEnter) / dt);
  if (!(steps < 1e9)) return std::nullopt;
  double ta = tEnter, fa = f(ta);
  if (fa == 0) return hitAt(ta);
  for (int64_t n = 1; n <= static_cast<int64_t>(steps); ++n) {
    const double tb = std::min(tEnter + double(n) * dt, tExit);
    const double fb = f(tb);
    if (fb == 0) return hitAt(tb);
    if ((fa < 0) != (fb < 0)) {
      double lo = ta, hiT = tb;
      for (int b = 0; b < options.maxBisections; ++b) {
        const double mid = 0.5 * (lo + hiT);
        const double fm = f(mid);
        if ((fm < 0) == (fa < 0))
          lo = mid;
        else
          hiT = mid;
      }
      return hitAt(0.5 * (lo + hiT));
    }
    ta = tb;
    fa = fb;
  }
  return std::nullopt;
}

}  // namespace

std::optional<GridHit> intersectDda(const CellField& field, const ActiveCellMask& mask,
                                    const Vec3& o, const Vec3& d, double tmin, double tmax,
                                    TraversalStats& stats) {
  return ddaImpl(field, mask, o, d, tmin, tmax, stats, false);
}

bool occludedDda(const CellField& field, const ActiveCellMask& mask, const Vec3& o, const Vec3& d,
                 double tmin, double tmax, TraversalStats& stats) {
  return ddaImpl(field, mask, o, d, tmin, tmax, stats, true).has_value();
}

std::optional<GridHit> intersectMarch(const CellField& field, double iso, const Vec3& o,
                                      const Vec3& d, double tmin, double tmax,
                                      TraversalStats& stats, const MarchOptions& options) {
  return marchImpl(field, iso, nullptr, o, d, tmin, tmax, stats, options);
}

bool occludedMarch(const CellField& field, double iso, const Vec3& o, const Vec3& d, double tmin,
                   double tmax, TraversalStats& stats, const MarchOptions& options) {
  return marchImpl(field, iso, nullptr, o, d, tmin, tmax, stats, options).has_value();
}

std::optional<GridHit> intersectMarch(const CellField& field, const ActiveCellMask& mask,
                                      const Vec3& o, const Vec3& d, double tmin, double tmax,
                                      TraversalStats& stats, const MarchOptions& options) {
  return marchImpl(field, mask.iso(), &mask, o, d, tmin, tmax, stats, options);
}

bool occludedMarch(const CellField& field, const ActiveCellMask& mask, const Vec3& o, const Vec3& d,
                   double tmin, double tmax, TraversalStats& stats, const MarchOptions& options) {
  return marchImpl(field, mask.iso(), &mask, o, d, tmin, tmax, stats, options).has_value();
}

}  // namespace isospline
