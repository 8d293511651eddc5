// The public root finder (root_find.h): the code of root_find_kernels.h for the x86-64 baseline,
// and the functions built on it.
#include "isospline/trace/root_find.h"

#include <algorithm>
#include <cmath>

#include "root_find_kernels.h"

namespace isospline {

using namespace root_find_kernel;

bool clipToBox(const Vec3& o, const Vec3& d, const Vec3& lo, const Vec3& hi, double& t0,
               double& t1) {
  double near = t0, far = t1;
  for (int axis = 0; axis < 3; ++axis) {
    const double oa = o[axis], da = d[axis];
    if (da == 0) {
      // Parallel to this slab: inside (faces included) or a miss. Also catches -0.
      if (!(oa >= lo[axis] && oa <= hi[axis])) return false;
      continue;
    }
    double tLo = (lo[axis] - oa) / da, tHi = (hi[axis] - oa) / da;
    if (std::isnan(tLo) || std::isnan(tHi)) return false;  // NaN origin or direction
    if (tLo > tHi) std::swap(tLo, tHi);
    near = std::max(near, tLo);
    far = std::min(far, tHi);
  }
  if (!(near <= far)) return false;
  t0 = near;
  t1 = far;
  return true;
}

unsigned clipToCellLanes16(const double* rays, unsigned lanes, const Vec3& cellOrigin, const float* tnear,
                           const float* tfar, double* t0, double* t1) {
  return clipLanesToCell16(rays, lanes, cellOrigin, tnear, tfar, t0, t1);
}

unsigned clipToCellLanes(const Vec3* o, const Vec3* d, int count, const Vec3& cellOrigin, double* t0, double* t1) {
  return clipLanesToCell(o, d, count, cellOrigin, t0, t1);
}

SegmentBlossoms segmentBlossoms(const Vec3& cellOrigin, const Vec3& o, const Vec3& d, double t0,
                                double t1) {
  const SegmentEnds ends = segmentEnds(cellOrigin, o, d, t0, t1);
  return blossomsOf(ends.u0, ends.u1);
}

std::array<double, 10> bernsteinAlongSegment(const std::array<float, 64>& bezier,
                                             const Vec3& cellOrigin, const Vec3& o, const Vec3& d,
                                             double t0, double t1, double iso) {
  return segmentCoefficients(bezier, segmentBlossoms(cellOrigin, o, d, t0, t1), iso);
}

void subBoxControlNet(const std::array<float, 64>& bezier, double iso, const Vec3& lo,
                      const Vec3& hi, double out[64]) {
  double M[3][4][4];
  for (int axis = 0; axis < 3; ++axis) axisBlossoms(lo[axis], hi[axis], M[axis]);
  subBoxNet(bezier, iso, M[0], M[1], M[2], out);
}

void beginFirstCrossingInCell(const std::array<float, 64>& bezier, const Vec3& cellOrigin, const Vec3& o,
                              const Vec3& d, double t0, double t1, double iso, RootStats& stats, RootSearch& out) {
  beginCellSearch(bezier, cellOrigin, o, d, t0, t1, iso, stats, out);
}

RootSearch beginFirstCrossingInCell(const std::array<float, 64>& bezier, const Vec3& cellOrigin,
                                    const Vec3& o, const Vec3& d, double t0, double t1, double iso,
                                    RootStats& stats) {
  RootSearch search;
  beginFirstCrossingInCell(bezier, cellOrigin, o, d, t0, t1, iso, stats, search);
  return search;
}

std::optional<double> firstCrossingInCell(const std::array<float, 64>& bezier,
                                          const Vec3& cellOrigin, const Vec3& o, const Vec3& d,
                                          double t0, double t1, double iso, RootStats& stats) {
  return finishFirstCrossing(beginFirstCrossingInCell(bezier, cellOrigin, o, d, t0, t1, iso, stats), stats);
}

std::optional<double> finishFirstCrossing(const RootSearch& search, RootStats& stats) {
  return finishCellSearch(search, stats);
}

void refinePendingRoots(const PendingRoot* const* pending, std::size_t count, double* roots, RootStats& stats) {
  refinePending(pending, count, roots, stats);
}

void refinePendingRoots(const PendingRoot* pending, std::size_t count, double* roots, RootStats& stats) {
  constexpr std::size_t kChunk = 16;
  const PendingRoot* pointers[kChunk];
  for (std::size_t first = 0; first < count; first += kChunk) {
    const std::size_t here = std::min(kChunk, count - first);
    for (std::size_t i = 0; i < here; ++i) pointers[i] = &pending[first + i];
    refinePendingRoots(pointers, here, roots + first, stats);
  }
}

namespace detail {

std::optional<double> firstCrossingInCellDoubleOnly(const std::array<float, 64>& bezier,
                                                    const Vec3& cellOrigin, const Vec3& o,
                                                    const Vec3& d, double t0, double t1,
                                                    double iso, RootStats& stats) {
  ++stats.calls;
  if (!(t0 <= t1)) return std::nullopt;  // also NaN
  RootSearch search;
  doublePass(bezier, segmentBlossoms(cellOrigin, o, d, t0, t1), length(d), t0, t1, iso, stats, search);
  return finishFirstCrossing(search, stats);
}

}  // namespace detail

std::optional<double> firstCrossingInCellBox(const std::array<float, 64>& bezier,
                                             const Vec3& cellOrigin, const Vec3& o, const Vec3& d,
                                             double tmin, double tmax, double iso,
                                             RootStats& stats) {
  double t0 = tmin, t1 = tmax;
  if (!clipToCell(o, d, cellOrigin, t0, t1)) return std::nullopt;
  return firstCrossingInCell(bezier, cellOrigin, o, d, t0, t1, iso, stats);
}

}  // namespace isospline
