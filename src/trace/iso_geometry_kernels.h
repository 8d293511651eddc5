// The code the cells' callbacks run (IsoGeometry's member templates on KernelTarget), for the files
// that compile it: iso_geometry.cpp for the x86-64 baseline, iso_geometry_avx2.cpp and
// iso_geometry_avx512.cpp for AVX2 and AVX-512 CPUs (core/cpu_features.h, KernelTarget). The helpers below have internal linkage, and the root
// finder's code comes from root_find_kernels.h the same way, so each file's instantiation runs its
// own copy of everything it calls, compiled for its target.
#pragma once

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <utility>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

#include "isospline/core/bit_count.h"
#include "isospline/core/cpu_features.h"
#include "isospline/core/lane_vectors.h"
#include "isospline/field/bezier_patch.h"
#include "isospline/trace/float_reject.h"
#include "isospline/trace/iso_cell_shell.h"
#include "isospline/trace/iso_geometry.h"
#include "isospline/trace/root_find.h"
#include "../field/bezier_patch_kernels.h"
#include "iso_cell_shell_kernels.h"
#include "root_find_kernels.h"

// A file that includes this header runs only some of these helpers.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"

namespace isospline {
namespace iso_geometry_kernel {
namespace {
constexpr int kBoxSteps = 255;
// The margin (voxels) by which a group's callback widens a cell's clipped box before skipping the
// cell: far above the root tolerance (kRootToleranceVoxel) and the rounding of the slab test, so
// a skipped cell is one whose own primitive the ray would not have reached, or that holds no root
// on the ray.
constexpr double kRunBoxMargin = 1e-3;
// q / 255 + shift for every box step q: the bounds callback's values (shift 0), and mayHitBox's
// widened by kRunBoxMargin below and above.
constexpr std::array<double, 256> boxSteps(double shift) {
  std::array<double, 256> steps{};
  for (int q = 0; q < 256; ++q) steps[std::size_t(q)] = q / double(kBoxSteps) + shift;
  return steps;
}
constexpr auto kStepOf = boxSteps(0), kLowerStepOf = boxSteps(-kRunBoxMargin), kUpperStepOf = boxSteps(kRunBoxMargin);

// A cell's place in its group's block, (a, b, c), and back: QuantizedBox::offset.
constexpr uint8_t offsetInBlock(const std::array<int64_t, 3>& cell) {
  constexpr auto& g = IsoGeometry::kGroupCells;
  return uint8_t(cell[0] % g[0] + g[0] * (cell[1] % g[1] + g[1] * (cell[2] % g[2])));
}
constexpr std::array<int, 3> blockOffset(uint8_t offset) {
  constexpr auto& g = IsoGeometry::kGroupCells;
  return {offset % g[0], offset / g[0] % g[1], offset / (g[0] * g[1])};
}

// A cell search's root-finder counters, into the thread's trace counters.
void count(TraceCounters& counters, const RootStats& stats) {
  counters.rootIterations += stats.iterations;
  counters.floatRejects += stats.floatRejects + stats.floatSplitRejects;
  counters.floatRoots += stats.floatRoots;
}

// Lane i of a ray packet, in index space: Embree applied the instance's inverse transform with the
// direction unnormalised, so t is the world distance. The tracer carries the same rays in double
// in the trace context (a single ray, or a packet's lanes by ray id), so embree and dda agree bit
// for bit; a caller without them (tests, the raw packet API) gets Embree's float copy.
std::pair<Vec3, Vec3> laneRay(const TraceContext& context, RTCRayN* ray, unsigned n, unsigned i) {
  if (context.laneCount > 0) {
    const unsigned lane = RTCRayN_id(ray, n, i);
    if (lane < context.laneCount)
      return {laneOrigin(context.laneRays, lane, context.laneCount), laneDirection(context.laneRays, lane, context.laneCount)};
  } else if (n == 1 && context.hasIndexRay) {
    return {context.indexOrigin, context.indexDirection};
  }
  return {Vec3{RTCRayN_org_x(ray, n, i), RTCRayN_org_y(ray, n, i), RTCRayN_org_z(ray, n, i)},
          Vec3{RTCRayN_dir_x(ray, n, i), RTCRayN_dir_y(ray, n, i), RTCRayN_dir_z(ray, n, i)}};
}

#if (defined(__x86_64__) || defined(__i386__)) && (defined(__GNUC__) || defined(__clang__))
#define ISOSPLINE_GEOMETRY_AVX512 1
ISOSPLINE_AVX512_BEGIN
// The active lanes of a 16-lane packet (bit i: valid[i] == -1), and in `ownRays` whether each
// active lane i carries ray id i (the tracer's own packet, not one Embree split): two vector
// compares instead of a loop of 16 (a fifth of the callback's own samples).
[[ISOSPLINE_AVX512_TARGET]] unsigned validLanes16(const int* valid, const unsigned* ids, bool& ownRays) {
  const __mmask16 active = _mm512_cmpeq_epi32_mask(_mm512_loadu_si512(valid), _mm512_set1_epi32(-1));
  const __m512i lanes = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  const __mmask16 own = _mm512_mask_cmpeq_epi32_mask(active, _mm512_loadu_si512(ids), lanes);
  ownRays = own == active;
  return active;
}
ISOSPLINE_AVX512_END
#endif

// The active lanes of a callback's packet (bit i: valid[i] == -1), and in `ownPacket` whether it
// is the tracer's 16-lane packet, lane i its ray i (TraceContext::laneRays by lane), on a CPU
// whose root finder runs AVX-512: then the callback tests eight lanes a vector.
unsigned activeLanes([[maybe_unused]] const TraceContext& context, const int* valid, [[maybe_unused]] RTCRayN* ray,
                     unsigned n, bool& ownPacket) {
#ifdef ISOSPLINE_GEOMETRY_AVX512
  if (n == 16 && context.laneCount == 16 && floatPassIsa() == SimdIsa::Avx512)
    return validLanes16(valid, &RTCRayN_id(ray, n, 0), ownPacket);
#endif
  ownPacket = false;
  unsigned lanes = 0;
  for (unsigned i = 0; i < n; ++i) lanes |= unsigned(valid[i] == -1) << i;
  return lanes;
}

// bezierPatchSample and bezierPatchGradients, the AVX2 and AVX-512 callbacks' from their own copy
// of the kernels: they are registered only where the CPU has AVX2, resp. AVX-512, where the public
// functions choose these same kernels (the same bits).
template <KernelTarget T>
FieldSample patchSample(const std::array<float, 64>& patch, const Vec3& local) {
#ifdef ISOSPLINE_PATCH_AVX2
  if constexpr (T != KernelTarget::Baseline) return bezier_patch_kernel::patchSampleAvx2(patch, local);
#endif
  return bezierPatchSample(patch, local);
}
template <KernelTarget T>
bool patchGradients(const std::array<float, 64>& patch, int count, const double* x, const double* y, const double* z,
                    double* gx, double* gy, double* gz) {
#ifdef ISOSPLINE_PATCH_AVX2
  if constexpr (T == KernelTarget::Avx512) {
    bezier_patch_kernel::patchGradientsAvx512(patch, count, x, y, z, gx, gy, gz);
    return true;
  }
#endif
  return bezierPatchGradients(patch, count, x, y, z, gx, gy, gz);
}
}  // namespace
}  // namespace iso_geometry_kernel

using namespace iso_geometry_kernel;

template <KernelTarget T>
IsoGeometry::GroupRay IsoGeometry::groupRay(const std::array<int64_t, 3>& block, const Vec3& o, const Vec3& d) {
  GroupRay r;
  for (int a = 0; a < 3; ++a) {
    for (int offset = 0; offset < kGroupCells[std::size_t(a)]; ++offset)
      r.corner[a][offset] = double(block[std::size_t(a)] + offset) - o[a];
    r.parallel[a] = d[a] == 0;
    r.inverse[a] = 1 / d[a];
  }
  return r;
}

template <KernelTarget T>
bool IsoGeometry::mayHitBox(unsigned cellIndex, const GroupRay& ray, double tnear, double tfar) const {
  const QuantizedBox& q = boxes_[cellIndex];
  const std::array<int, 3> offset = blockOffset(q.offset);
  double near = tnear, far = tfar;
  for (int a = 0; a < 3; ++a) {
    // The widened box relative to the ray's origin. (Rounded in another order than the box the
    // bounds callback gives Embree: both are within an ulp of each other, far inside the margin.)
    const double corner = ray.corner[a][offset[a]];
    const double lo = corner + kLowerStepOf[q.lo[a]], hi = corner + kUpperStepOf[q.hi[a]];
    if (ray.parallel[a]) {
      if (!(lo <= 0 && 0 <= hi)) return false;  // the origin outside this slab
      continue;
    }
    // By the inverse direction, not a division: off by an ulp or two of t, which the margin
    // covers many times over.
    double t0 = lo * ray.inverse[a], t1 = hi * ray.inverse[a];
    if (t0 > t1) std::swap(t0, t1);
    near = std::max(near, t0);
    far = std::min(far, t1);
  }
  return !(near > far);  // NaN rays go on to the cell code, which rejects them
}

template <KernelTarget T>
void IsoGeometry::beginVisit(unsigned cellIndex, CellVisit& cell) const {
  if (shells_.empty()) {
    cell.id = cells_[cellIndex];
    cell.shell = nullptr;
  } else {
    cell.id = shells_[cellIndex].id;
    cell.shell = &shells_[cellIndex].shell;
  }
  cell.index = bounds_.cellIndex(cell.id);
  cell.origin = Vec3{double(cell.index[0]), double(cell.index[1]), double(cell.index[2])};
  cell.patch = nullptr;
}

template <KernelTarget T>
void IsoGeometry::searchCell(CellVisit& cell, const Vec3& o, const Vec3& d, double tnear, double tfar,
                             TraceCounters& counters, PatchCache* patches, double* entry, RootStats& stats,
                             RootSearch& out) const {
  ++counters.callbacks;
  const Vec3& lo = cell.origin;
  // Embree's tfar is the current closest hit, not the cell exit (embree#372): the DDA's per-cell
  // code clips to the cell box itself, and running the same steps keeps both paths bit-identical
  // (firstCrossingInCellBox's clipToCell and firstCrossingInCell, with the entry kept for the tie
  // rule of the callbacks, and the patch fetched only for a ray still inside the cell).
  double t0 = tnear, t1 = tfar;
  if (!clipToCell(o, d, lo, t0, t1)) return out.clear();
  if (entry) *entry = t0;
  // Beside the cell's sheet of surface: no root on the segment (iso_cell_shell.h), so none to find.
  if (cell.shell && segmentMissesShell(*cell.shell, o - lo, d, t0, t1)) {
    ++counters.shellRejects;
    return out.clear();
  }
  searchSegment<T>(cell, o, d, t0, t1, patches, stats, out);
}

template <KernelTarget T>
const std::array<float, 64>& IsoGeometry::patchOf(CellVisit& cell, PatchCache* patches) const {
  // The cache's entry stays put while the callback looks up no other cell.
  if (!cell.patch) {
    const auto& c = cell.index;
    if (patches) {
      cell.patch = &patches->patch(field_, cell.id, c[0], c[1], c[2]);
    } else {
      cell.converted = field_.cellBezier(c[0], c[1], c[2]);
      cell.patch = &cell.converted;
    }
  }
  return *cell.patch;
}

template <KernelTarget T>
void IsoGeometry::searchSegment(CellVisit& cell, const Vec3& o, const Vec3& d, double t0, double t1,
                                PatchCache* patches, RootStats& stats, RootSearch& out) const {
  root_find_kernel::beginCellSearch(patchOf<T>(cell, patches), cell.origin, o, d, t0, t1, iso_, stats, out);
}

template <KernelTarget T>
std::optional<double> IsoGeometry::intersectCell(unsigned cellIndex, const Vec3& o, const Vec3& d, double tnear,
                                                 double tfar, TraceCounters& counters, RootStats& stats,
                                                 PatchCache* patches, double* entry) const {
  CellVisit cell;
  beginVisit<T>(cellIndex, cell);
  RootSearch search;
  searchCell<T>(cell, o, d, tnear, tfar, counters, patches, entry, stats, search);
  return root_find_kernel::finishCellSearch(search, stats);
}

template <KernelTarget T>
void IsoGeometry::recordGradient(const TraceContext& context, RTCRayN* ray, unsigned n, unsigned i,
                                 const std::array<float, 64>& patch, const Vec3& cellOrigin, const Vec3& o,
                                 const Vec3& d, double root) {
  if (!context.hitGradients) return;
  const unsigned lane = RTCRayN_id(ray, n, i);
  if (lane >= context.hitGradientCount) return;
  // The same operations on the same double ray and root in every path (single rays, packets,
  // cell groups), so their gradients, like their roots, agree bit for bit.
  context.hitGradients[lane] = patchSample<T>(patch, (o - cellOrigin) + d * root).gradient;
}

template <KernelTarget T>
void IsoGeometry::recordGradients(const TraceContext& context, RTCRayN* ray, unsigned n,
                                  const std::array<float, 64>& patch, const Vec3& cellOrigin, const unsigned* lanes,
                                  const double* roots, unsigned count) {
  if (!context.hitGradients) return;
  // Each lane's local point by recordGradient's operations, then the gradients side by side.
  // Only the first `count` points are read (bezierPatchGradients loads its last vector under a
  // mask): no zeroing, which GCC emits as a `rep stos` per array.
  alignas(64) double x[16], y[16], z[16], gx[16], gy[16], gz[16];
  for (unsigned k = 0; k < count; ++k) {
    const auto [o, d] = laneRay(context, ray, n, lanes[k]);
    const Vec3 local = (o - cellOrigin) + d * roots[k];
    x[k] = local.x, y[k] = local.y, z[k] = local.z;
  }
  // Side by side from four (BM_BezierPatchGradients: 58 ns for up to eight points, one point
  // alone 17 ns); bezierPatchSample's bits either way.
  if (count < 4 || !patchGradients<T>(patch, int(count), x, y, z, gx, gy, gz))
    for (unsigned k = 0; k < count; ++k) {
      const Vec3 g = patchSample<T>(patch, {x[k], y[k], z[k]}).gradient;
      gx[k] = g.x, gy[k] = g.y, gz[k] = g.z;
    }
  for (unsigned k = 0; k < count; ++k) {
    const unsigned lane = RTCRayN_id(ray, n, lanes[k]);
    if (lane < context.hitGradientCount) context.hitGradients[lane] = {gx[k], gy[k], gz[k]};
  }
}

template <KernelTarget T>
void IsoGeometry::intersectCallback(const RTCIntersectFunctionNArguments* args) {
  const auto* self = static_cast<const IsoGeometry*>(args->geometryUserPtr);
  auto* context = reinterpret_cast<TraceContext*>(args->context);
  makeLaneRays(*context);
  TraceCounters& counters = *context->counters;
  const unsigned n = args->N;
  RTCRayN* ray = RTCRayHitN_RayN(args->rayhit, n);
  RTCHitN* hit = RTCRayHitN_HitN(args->rayhit, n);
  const auto [first, last] = self->cellsOfPrimitive(args->primID);
  // Cells are not visited front to back, and single rays and packets visit them in different
  // orders: keep a root if it beats the current closest hit, or ties it (in float, e.g. on a face
  // shared by two cells) in this surface and lies in the cell the ray enters first (then the lower
  // cell id): the hit is then the same whatever the order, and is the one the front-to-back DDA
  // finds. The cell's entry t rides in u, which implicit hits do not use. The hit's primID is the
  // cell's index among the kept cells, not the group's.
  // True: the root is lane i's hit now.
  auto accept = [&](unsigned i, uint32_t cell, double root, double entry) {
    const float tfar = RTCRayN_tfar(ray, n, i);
    const float t = float(root), entered = float(entry);
    if (!(t < tfar)) {
      const bool sameSurface = t == tfar && RTCHitN_geomID(hit, n, i) == args->geomID &&
                               RTCHitN_instID(hit, n, i, 0) == args->context->instID[0];
      if (!sameSurface) return false;
      const float otherEntry = RTCHitN_u(hit, n, i);
      if (!(entered < otherEntry ||
            (entered == otherEntry && self->cells_[cell] < self->cells_[RTCHitN_primID(hit, n, i)])))
        return false;
    }
    ++counters.roots;
    RTCRayN_tfar(ray, n, i) = t;
    RTCHitN_u(hit, n, i) = entered;
    RTCHitN_v(hit, n, i) = 0.0f;
    RTCHitN_Ng_x(hit, n, i) = 0.0f;  // the normal comes later, for the accepted hit only
    RTCHitN_Ng_y(hit, n, i) = 0.0f;
    RTCHitN_Ng_z(hit, n, i) = 0.0f;
    RTCHitN_primID(hit, n, i) = cell;
    RTCHitN_geomID(hit, n, i) = args->geomID;
    RTCHitN_instID(hit, n, i, 0) = args->context->instID[0];
    return true;
  };

  // Embree 3's widest packet: 16 lanes.
  constexpr unsigned kMaxLanes = 16;
  if (last - first == 1 && n <= kMaxLanes) {
    // One cell, several lanes (a packet): each lane's search, then the pending refinements side
    // by side (refinePendingRoots: the same bits as one at a time). Each lane meets this cell
    // once, so the order of the acceptances does not matter.
    // Each lane searches into the next free slot, which a pending interval then keeps.
    RootSearch searches[kMaxLanes];  // filled, not zeroed (root_find.h)
    const PendingRoot* pending[kMaxLanes];
    unsigned pendingLane[kMaxLanes];
    double pendingEntry[kMaxLanes];
    unsigned pendingCount = 0;
    CellVisit cell;  // the same for every lane
    self->beginVisit<T>(first, cell);
    // searchCell's clip and shell test for four lanes at a time (clipToCellLanes,
    // segmentsMissShell: the same answers, vector lanes instead of one lane after another), then
    // the root search of each lane left.
    // One tally for the callback's searches and refinements (RootStats is 88 bytes to zero).
    RootStats stats;
    // The roots accepted here, whose gradients are computed together at the end
    // (recordGradients: side by side, the same bits as one at a time).
    unsigned acceptedLane[kMaxLanes], acceptedCount = 0;
    double acceptedRoot[kMaxLanes];
    auto acceptRoot = [&](unsigned i, double root, double entry) {
      if (!accept(i, first, root, entry)) return;
      acceptedLane[acceptedCount] = i;
      acceptedRoot[acceptedCount] = root;
      ++acceptedCount;
    };
    // Lane i's root search on its clipped segment [t0, t1]; a pending root stays in its slot.
    auto searchLane = [&](unsigned i, const Vec3& o, const Vec3& d, double t0, double t1) {
      RootSearch& search = searches[pendingCount];
      self->searchSegment<T>(cell, o, d, t0, t1, context->patches, stats, search);
      if (search.root) acceptRoot(i, *search.root, t0);  // the entry t: the clipped start
      if (!search.pending) return;
      pending[pendingCount] = &*search.pending;
      pendingLane[pendingCount] = i;
      pendingEntry[pendingCount] = t0;
      ++pendingCount;
    };
    bool ownLanes;
    const unsigned valid = activeLanes(*context, args->valid, ray, n, ownLanes);  // bit i: lane i
    if (ownLanes) {
      // The tracer's 16-lane packet: its rays by component (TraceContext::laneRays) and Embree's
      // t ranges go to the clip and the shell test as vectors, eight lanes each (clipToCellLanes16,
      // segmentsMissShell16: the same answers as the four-lane path below), then each lane left is
      // searched, in increasing lane order as below.
      alignas(64) double t0[16], t1[16];
      counters.callbacks += unsigned(bitCount(valid));
      const unsigned meets = root_find_kernel::clipLanesToCell16(context->laneRays, valid, cell.origin, &RTCRayN_tnear(ray, n, 0),
                                               &RTCRayN_tfar(ray, n, 0), t0, t1);
      const unsigned misses =
          cell.shell && meets ? iso_cell_shell_kernel::lanesMissShell16(*cell.shell, context->laneRays, cell.origin, t0, t1, meets) : 0;
      counters.shellRejects += unsigned(bitCount(misses));
      for (unsigned rest = meets & ~misses; rest != 0; rest &= rest - 1) {
        const unsigned i = unsigned(std::countr_zero(rest));
        searchLane(i, laneOrigin(context->laneRays, i, 16), laneDirection(context->laneRays, i, 16), t0[i], t1[i]);
      }
    } else {
      unsigned lanes[kMaxLanes], active = 0;
      for (unsigned i = 0; i < n; ++i)
        if (valid >> i & 1) lanes[active++] = i;
      for (unsigned base = 0; base < active; base += 4) {
        const int count = int(std::min(4u, active - base));
        // Only the lanes used are written (core/lane_vectors.h: no zeroing first).
        LaneVectors<4> o, d, local;
        double t0[4], t1[4];
        for (int l = 0; l < count; ++l) {
          const unsigned i = lanes[base + unsigned(l)];
          const auto [origin, direction] = laneRay(*context, ray, n, i);
          std::construct_at(&o.v[l], origin);
          std::construct_at(&d.v[l], direction);
          std::construct_at(&local.v[l], origin - cell.origin);
          t0[l] = RTCRayN_tnear(ray, n, i);
          t1[l] = RTCRayN_tfar(ray, n, i);
        }
        counters.callbacks += unsigned(count);
        const unsigned meets = root_find_kernel::clipLanesToCell(o.v, d.v, count, cell.origin, t0, t1);
        const unsigned misses =
            cell.shell && meets ? iso_cell_shell_kernel::lanesMissShell(*cell.shell, local.v, d.v, t0, t1, count) & meets : 0;
        counters.shellRejects += unsigned(bitCount(misses));
        for (int l = 0; l < count; ++l)
          if ((meets & ~misses) >> l & 1) searchLane(lanes[base + unsigned(l)], o.v[l], d.v[l], t0[l], t1[l]);
      }
    }
    double roots[kMaxLanes];
    if (pendingCount > 0) root_find_kernel::refinePending(pending, pendingCount, roots, stats);
    count(counters, stats);
    for (unsigned p = 0; p < pendingCount; ++p) acceptRoot(pendingLane[p], roots[p], pendingEntry[p]);
    if (acceptedCount > 0) recordGradients<T>(*context, ray, n, *cell.patch, cell.origin, acceptedLane, acceptedRoot, acceptedCount);
    return;
  }

  const std::array<int64_t, 3> block = self->blockOf(args->primID);
  RootStats stats;  // for all the lanes and cells
  for (unsigned i = 0; i < n; ++i) {
    if (args->valid[i] != -1) continue;
    const auto [o, d] = laneRay(*context, ray, n, i);
    const GroupRay boxRay = groupRay<T>(block, o, d);
    // The group's cells in any order: the tie rule of accept makes the hit the same whatever it is.
    std::optional<std::pair<uint32_t, double>> accepted;  // this callback's last accepted cell and root
    for (uint32_t cell = first; cell < last; ++cell) {
      const float tfar = RTCRayN_tfar(ray, n, i);
      const float tnear = RTCRayN_tnear(ray, n, i);
      // Embree tested a lone cell's box already; in a larger group, skip the cells whose box the
      // ray misses, as their own primitives would have been skipped.
      if (!self->mayHitBox<T>(cell, boxRay, tnear, tfar)) continue;
      double entry = 0;
      const auto root = self->intersectCell<T>(cell, o, d, tnear, tfar, counters, stats, context->patches, &entry);
      if (root && accept(i, cell, *root, entry)) accepted = {cell, *root};
    }
    if (accepted && context->hitGradients) {
      CellVisit visit;
      self->beginVisit<T>(accepted->first, visit);
      recordGradient<T>(*context, ray, n, i, self->patchOf<T>(visit, context->patches), visit.origin, o, d,
                     accepted->second);
    }
  }
  count(counters, stats);
}

template <KernelTarget T>
void IsoGeometry::occludedCallback(const RTCOccludedFunctionNArguments* args) {
  const auto* self = static_cast<const IsoGeometry*>(args->geometryUserPtr);
  auto* context = reinterpret_cast<TraceContext*>(args->context);
  makeLaneRays(*context);
  TraceCounters& counters = *context->counters;
  const unsigned n = args->N;
  RTCRayN* ray = args->ray;
  const auto [first, last] = self->cellsOfPrimitive(args->primID);
  const std::array<int64_t, 3> block = last - first > 1 ? self->blockOf(args->primID) : std::array<int64_t, 3>{};
  RootStats stats;  // for all the lanes and cells
  for (unsigned i = 0; i < n; ++i) {
    if (args->valid[i] != -1) continue;
    const auto [o, d] = laneRay(*context, ray, n, i);
    const GroupRay boxRay = last - first > 1 ? groupRay<T>(block, o, d) : GroupRay{};
    const float tfar = RTCRayN_tfar(ray, n, i);
    const float tnear = RTCRayN_tnear(ray, n, i);
    for (uint32_t cell = first; cell < last; ++cell) {
      if (last - first > 1 && !self->mayHitBox<T>(cell, boxRay, tnear, tfar)) continue;
      const auto root = self->intersectCell<T>(cell, o, d, tnear, tfar, counters, stats, context->patches);
      if (!root || !(float(*root) <= tfar)) continue;
      ++counters.roots;
      // Embree 3's convention for "occluded".
      RTCRayN_tfar(ray, n, i) = -std::numeric_limits<float>::infinity();
      break;
    }
  }
  count(counters, stats);
}

}  // namespace isospline

#pragma GCC diagnostic pop
