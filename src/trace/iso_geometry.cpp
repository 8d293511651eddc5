#include "isospline/trace/iso_geometry.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "isospline/trace/iso_cell_box.h"
#include "isospline/trace/root_find.h"

namespace isospline {

namespace {
constexpr int kBoxSteps = 255;
// One clipping round: a second one (blossom the patch onto the box, clip again) cut callbacks per
// ray only 3% more on Marschner-Lobb 256^3 for 25% more build time (docs/renderer.md).
constexpr int kClipRounds = 1;
constexpr std::size_t kRefineChunk = 4096;
}  // namespace

IsoGeometry::IsoGeometry(RTCDevice device, const SplineField& field, const CellBounds& bounds, double iso,
                         const std::vector<uint32_t>& candidateCells)
    : field_(field), bounds_(bounds), iso_(iso) {
  // Clip every candidate in parallel chunks; concatenating the chunks in order keeps the cell ids
  // ascending, so the primitives (and the image) do not depend on the thread count.
  const std::size_t chunks = (candidateCells.size() + kRefineChunk - 1) / kRefineChunk;
  std::vector<std::vector<uint32_t>> keptCells(chunks);
  std::vector<std::vector<QuantizedBox>> keptBoxes(chunks);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, chunks), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t chunk = r.begin(); chunk != r.end(); ++chunk) {
      const std::size_t end = std::min(candidateCells.size(), (chunk + 1) * kRefineChunk);
      for (std::size_t n = chunk * kRefineChunk; n < end; ++n) {
        const auto c = bounds.cellIndex(candidateCells[n]);
        const std::optional<LocalBox> box = isoCellBox(field.cellBezier(c[0], c[1], c[2]), iso, kClipRounds);
        if (!box) continue;
        QuantizedBox q;
        for (int a = 0; a < 3; ++a) {
          q.lo[a] = uint8_t(std::clamp(std::floor(box->lo[a] * kBoxSteps), 0.0, double(kBoxSteps)));
          q.hi[a] = uint8_t(std::clamp(std::ceil(box->hi[a] * kBoxSteps), 0.0, double(kBoxSteps)));
        }
        keptCells[chunk].push_back(candidateCells[n]);
        keptBoxes[chunk].push_back(q);
      }
    }
  });
  std::size_t total = 0;
  for (const auto& part : keptCells) total += part.size();
  cells_.reserve(total);
  boxes_.reserve(total);
  for (std::size_t chunk = 0; chunk < chunks; ++chunk) {
    cells_.insert(cells_.end(), keptCells[chunk].begin(), keptCells[chunk].end());
    boxes_.insert(boxes_.end(), keptBoxes[chunk].begin(), keptBoxes[chunk].end());
  }

  geometry_ = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_USER);
  rtcSetGeometryUserPrimitiveCount(geometry_, static_cast<unsigned>(cells_.size()));
  // The bounds callback's own userPtr argument is ignored by Embree 3 (embree#432): everything
  // goes through the geometry user pointer.
  rtcSetGeometryUserData(geometry_, this);
  rtcSetGeometryBoundsFunction(geometry_, &IsoGeometry::boundsCallback, nullptr);
  rtcSetGeometryIntersectFunction(geometry_, &IsoGeometry::intersectCallback);
  rtcSetGeometryOccludedFunction(geometry_, &IsoGeometry::occludedCallback);
  rtcCommitGeometry(geometry_);
}

IsoGeometry::~IsoGeometry() {
  if (geometry_) rtcReleaseGeometry(geometry_);
}

unsigned IsoGeometry::attachTo(RTCScene scene) { return rtcAttachGeometry(scene, geometry_); }

void IsoGeometry::boundsCallback(const RTCBoundsFunctionArguments* args) {
  const auto* self = static_cast<const IsoGeometry*>(args->geometryUserPtr);
  const auto c = self->bounds_.cellIndex(self->cells_[args->primID]);
  const QuantizedBox& q = self->boxes_[args->primID];
  // The clipped box in index space, rounded outwards to float (the scene is built robust, so a
  // ray touching the box still enters it). The callback itself clips to the whole cell, as the
  // DDA does: the box only decides which rays reach it, and a root lies inside it.
  auto below = [](double v) { return std::nextafter(float(v), -std::numeric_limits<float>::infinity()); };
  auto above = [](double v) { return std::nextafter(float(v), std::numeric_limits<float>::infinity()); };
  RTCBounds* b = args->bounds_o;
  b->lower_x = below(double(c[0]) + q.lo[0] / double(kBoxSteps));
  b->lower_y = below(double(c[1]) + q.lo[1] / double(kBoxSteps));
  b->lower_z = below(double(c[2]) + q.lo[2] / double(kBoxSteps));
  b->upper_x = above(double(c[0]) + q.hi[0] / double(kBoxSteps));
  b->upper_y = above(double(c[1]) + q.hi[1] / double(kBoxSteps));
  b->upper_z = above(double(c[2]) + q.hi[2] / double(kBoxSteps));
}

std::optional<double> IsoGeometry::intersectCell(unsigned primId, const Vec3& o, const Vec3& d, double tnear,
                                                 double tfar, TraceCounters& counters, PatchCache* patches,
                                                 double* entry) const {
  ++counters.callbacks;
  const uint32_t cell = cells_[primId];
  const auto c = bounds_.cellIndex(cell);
  const Vec3 lo{double(c[0]), double(c[1]), double(c[2])};
  // Embree's tfar is the current closest hit, not the cell exit (embree#372): the DDA's per-cell
  // code clips to the cell box itself, and running the same code keeps both paths bit-identical
  // (this is firstCrossingInCellBox, with the entry kept for the tie rule of the callbacks).
  double t0 = tnear, t1 = tfar;
  if (!clipToBox(o, d, lo, lo + Vec3{1, 1, 1}, t0, t1)) return std::nullopt;
  if (entry) *entry = t0;
  std::array<float, 64> converted;
  const std::array<float, 64>& patch =
      patches ? patches->patch(field_, cell, c[0], c[1], c[2]) : (converted = field_.cellBezier(c[0], c[1], c[2]));
  RootStats stats;
  const auto root = firstCrossingInCell(patch, lo, o, d, t0, t1, iso_, stats);
  counters.rootIterations += stats.iterations;
  counters.floatRejects += stats.floatRejects;
  return root;
}

// Lane i of a ray packet, in index space: Embree applied the instance's inverse transform with the
// direction unnormalised, so t is the world distance. The tracer carries the same rays in double
// in the trace context (a single ray, or a packet's lanes by ray id), so embree and dda agree bit
// for bit; a caller without them (tests, the raw packet API) gets Embree's float copy.
static std::pair<Vec3, Vec3> laneRay(const TraceContext& context, RTCRayN* ray, unsigned n, unsigned i) {
  if (context.laneCount > 0) {
    const unsigned lane = RTCRayN_id(ray, n, i);
    if (lane < context.laneCount) return {context.laneOrigins[lane], context.laneDirections[lane]};
  } else if (n == 1 && context.hasIndexRay) {
    return {context.indexOrigin, context.indexDirection};
  }
  return {Vec3{RTCRayN_org_x(ray, n, i), RTCRayN_org_y(ray, n, i), RTCRayN_org_z(ray, n, i)},
          Vec3{RTCRayN_dir_x(ray, n, i), RTCRayN_dir_y(ray, n, i), RTCRayN_dir_z(ray, n, i)}};
}

void IsoGeometry::intersectCallback(const RTCIntersectFunctionNArguments* args) {
  const auto* self = static_cast<const IsoGeometry*>(args->geometryUserPtr);
  auto* context = reinterpret_cast<TraceContext*>(args->context);
  TraceCounters& counters = *context->counters;
  const unsigned n = args->N;
  RTCRayN* ray = RTCRayHitN_RayN(args->rayhit, n);
  RTCHitN* hit = RTCRayHitN_HitN(args->rayhit, n);
  for (unsigned i = 0; i < n; ++i) {
    if (args->valid[i] != -1) continue;
    const auto [o, d] = laneRay(*context, ray, n, i);
    const float tfar = RTCRayN_tfar(ray, n, i);
    double entry = 0;
    const auto root =
        self->intersectCell(args->primID, o, d, RTCRayN_tnear(ray, n, i), tfar, counters, context->patches, &entry);
    if (!root) continue;
    // Cells are not visited front to back, and single rays and packets visit them in different
    // orders: keep a root if it beats the current closest hit, or ties it (in float, e.g. on a
    // face shared by two cells) in this surface and lies in the cell the ray enters first (then
    // the lower primitive id): the hit is then the same whatever the order, and is the one the
    // front-to-back DDA finds. The cell's entry t rides in u, which implicit hits do not use.
    const float t = float(*root), entered = float(entry);
    if (!(t < tfar)) {
      const bool sameSurface = t == tfar && RTCHitN_geomID(hit, n, i) == args->geomID &&
                               RTCHitN_instID(hit, n, i, 0) == args->context->instID[0];
      if (!sameSurface) continue;
      const float otherEntry = RTCHitN_u(hit, n, i);
      if (!(entered < otherEntry || (entered == otherEntry && args->primID < RTCHitN_primID(hit, n, i)))) continue;
    }
    ++counters.roots;
    RTCRayN_tfar(ray, n, i) = t;
    RTCHitN_u(hit, n, i) = entered;
    RTCHitN_v(hit, n, i) = 0.0f;
    RTCHitN_Ng_x(hit, n, i) = 0.0f;  // the normal comes later, for the accepted hit only
    RTCHitN_Ng_y(hit, n, i) = 0.0f;
    RTCHitN_Ng_z(hit, n, i) = 0.0f;
    RTCHitN_primID(hit, n, i) = args->primID;
    RTCHitN_geomID(hit, n, i) = args->geomID;
    RTCHitN_instID(hit, n, i, 0) = args->context->instID[0];
  }
}

void IsoGeometry::occludedCallback(const RTCOccludedFunctionNArguments* args) {
  const auto* self = static_cast<const IsoGeometry*>(args->geometryUserPtr);
  auto* context = reinterpret_cast<TraceContext*>(args->context);
  TraceCounters& counters = *context->counters;
  const unsigned n = args->N;
  RTCRayN* ray = args->ray;
  for (unsigned i = 0; i < n; ++i) {
    if (args->valid[i] != -1) continue;
    const auto [o, d] = laneRay(*context, ray, n, i);
    const float tfar = RTCRayN_tfar(ray, n, i);
    const auto root = self->intersectCell(args->primID, o, d, RTCRayN_tnear(ray, n, i), tfar, counters, context->patches);
    if (!root || !(float(*root) <= tfar)) continue;
    ++counters.roots;
    // Embree 3's convention for "occluded".
    RTCRayN_tfar(ray, n, i) = -std::numeric_limits<float>::infinity();
  }
}

}  // namespace isospline
