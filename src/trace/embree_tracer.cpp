#include "isospline/trace/embree_tracer.h"

#include <fmt/format.h>

#include <algorithm>
#if (defined(__x86_64__) || defined(__i386__)) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>
#define ISOSPLINE_TRACER_AVX512 1
#endif
#include <array>
#include <limits>
#include <memory>
#include <new>

#include "isospline/core/check.h"
#include "isospline/core/cpu_features.h"
#include "isospline/core/error.h"
#include "isospline/core/lane_vectors.h"

namespace isospline {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

float embreeFar(double tfar) { return tfar == kInf ? std::numeric_limits<float>::infinity() : float(tfar); }

void setIdOf(std::vector<int>& surfaceOfGeom, unsigned id, int surface) {
  surfaceOfGeom.resize(std::max<std::size_t>(surfaceOfGeom.size(), id + 1), -1);
  surfaceOfGeom[id] = surface;
}

// No rotation or shear: each axis of index space maps to the same world axis (scaled, maybe flipped).
bool isDiagonal(const Mat3& a) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c)
      if (r != c && a.m[std::size_t(r)][std::size_t(c)] != 0) return false;
  return true;
}

#ifdef ISOSPLINE_TRACER_AVX512
const bool kIndexRaysAvx512 = cpuHasAvx512();

ISOSPLINE_AVX512_BEGIN
// Affine::point of each of 16 rays' origins and Affine::vector of their directions, by component
// into rays[c][lane] (origin x, y, z, direction x, y, z): the same products and sums per lane
// (((m_r0 x + m_r1 y) + m_r2 z), + offset for points), eight lanes a vector, gathered from the
// packet's rays.
[[ISOSPLINE_AVX512_TARGET]] void indexRays16(const Affine& transform, const Ray* rays, double (*out)[16]) {
  static_assert(sizeof(Ray) == 6 * sizeof(double));
  const __m256i stride = _mm256_setr_epi32(0, 6, 12, 18, 24, 30, 36, 42);
  for (int h = 0; h < 2; ++h) {
    const double* base = &rays[8 * h].origin.x;
    __m512d c[6];
    for (int k = 0; k < 6; ++k) c[k] = _mm512_i32gather_pd(stride, base + k, 8);
    for (int r = 0; r < 3; ++r) {
      const __m512d m0 = _mm512_set1_pd(transform.linear.m[r][0]), m1 = _mm512_set1_pd(transform.linear.m[r][1]),
                    m2 = _mm512_set1_pd(transform.linear.m[r][2]);
      const __m512d origin = _mm512_add_pd(
          _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(m0, c[0]), _mm512_mul_pd(m1, c[1])), _mm512_mul_pd(m2, c[2])),
          _mm512_set1_pd(transform.offset[r]));
      const __m512d direction =
          _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(m0, c[3]), _mm512_mul_pd(m1, c[4])), _mm512_mul_pd(m2, c[5]));
      _mm512_store_pd(&out[r][8 * h], origin);
      _mm512_store_pd(&out[3 + r][8 * h], direction);
    }
  }
}
ISOSPLINE_AVX512_END
#endif

}  // namespace

BvhQuality resolveBvhQuality(BvhQuality quality, uint64_t candidateCells, uint64_t primaryRays) {
  if (quality != BvhQuality::Auto) return quality;
  // About one candidate cell per primary ray is where the two meet (docs/renderer.md, "BVH quality").
  return candidateCells >= primaryRays ? BvhQuality::Low : BvhQuality::Medium;
}

int cellBoxClipRounds(uint64_t candidateCells, uint64_t primaryRays) {
  // Measured at 1024^2 (docs/renderer.md, "Clipped cell boxes"): head-bone (21 rays per
  // candidate) loses 27% of its callbacks to a second round and 7% more to a third for 0.005 s of
  // build; Marschner-Lobb 256^3 (2 rays per candidate) 3% to a second round for 0.06 s.
  const uint64_t cells = std::max<uint64_t>(candidateCells, 1);
  return primaryRays >= 16 * cells ? 3 : primaryRays >= 8 * cells ? 2 : 1;
}

EmbreeTracer::EmbreeTracer(const EmbreeDevice& device, const SplineField& field, const CellBounds& bounds,
                           const std::vector<TraceSurface>& surfaces, Implicit implicit, BvhQuality quality,
                           uint64_t primaryRays)
    : indexFromWorld_(field.indexFromWorld()), builds_(surfaces.size()), isoOfSurface_(surfaces.size(), nullptr) {
  const int64_t baseline = device.allocatedBytes();
  // Implicit surfaces alone on a grid without rotation: the cells go straight into the top scene,
  // boxed in world space (IsoGeometry::boxInWorld, exact up to rounding outwards), with no
  // instance to enter (its transform of every packet and a second BVH: 0.5-1.4% of a render).
  // Their callbacks read the index-space rays from the trace context either way. Otherwise (a
  // rotated grid, whose world boxes would be looser, or meshes beside, whose BVH would take the
  // cells' flags and quality) the cells sit in a child scene in index space, instanced.
  const bool anyMesh = std::any_of(surfaces.begin(), surfaces.end(), [](const TraceSurface& s) { return s.isMesh(); });
  flatCells_ = implicit == Implicit::Traced && !anyMesh && isDiagonal(field.worldFromIndex().linear);
  // Robust: rays along shared cell faces; compact: the BVH of ~10^6 user primitives is the
  // largest allocation of a render (<= 100 B per active cell, docs/renderer.md).
  const auto cellSceneFlags = RTCSceneFlags(RTC_SCENE_FLAG_ROBUST | RTC_SCENE_FLAG_COMPACT);
  top_ = EmbreeScene(device, flatCells_ ? cellSceneFlags : RTC_SCENE_FLAG_NONE);
  // The candidate cells of every implicit surface first (grouped by macrocell, no global sort),
  // so that "auto" can weigh their number against the rays.
  struct Candidates {
    std::vector<uint32_t> cells, macrocellStarts;
  };
  std::vector<Candidates> candidates(surfaces.size());
  uint64_t candidateTotal = 0;
  for (std::size_t s = 0; s < surfaces.size(); ++s) {
    const TraceSurface& surface = surfaces[s];
    SurfaceBuild& build = builds_[s];
    if (surface.isMesh()) {
      build.primitives = surface.mesh->triangles.size();
      if (surface.mesh->triangles.empty()) continue;
      meshGeometries_.push_back(std::make_unique<MeshGeometry>(device.get(), surface.mesh));
      setIdOf(surfaceOfTopGeom_, meshGeometries_.back()->attachTo(top_.get()), int(s));
      continue;
    }
    if (implicit == Implicit::Skipped) continue;
    try {
      candidates[s].cells = bounds.activeCellsByMacrocell(surface.iso, candidates[s].macrocellStarts, &build.selection);
    } catch (const std::bad_alloc&) {
      throw Error(fmt::format("surfaces[{}]", s), fmt::format("out of memory selecting the cells of isovalue {:g}", surface.iso));
    }
    build.candidateCells = candidates[s].cells.size();
    candidateTotal += build.candidateCells;
  }
  quality_ = resolveBvhQuality(quality, candidateTotal, primaryRays);
  // Auto's first-image mode: where it chose the low-quality build, the clip goes too (about one
  // candidate per primary ray and up, the clip costs more than the callbacks it saves in a frame).
  clipRounds_ = quality == BvhQuality::Auto && quality_ == BvhQuality::Low ? 0 : cellBoxClipRounds(candidateTotal, primaryRays);
  if (implicit == Implicit::Traced) {
    if (!flatCells_) child_ = EmbreeScene(device, cellSceneFlags);
    rtcSetSceneBuildQuality(cellScene(), quality_ == BvhQuality::Low    ? RTC_BUILD_QUALITY_LOW
                                         : quality_ == BvhQuality::High ? RTC_BUILD_QUALITY_HIGH
                                                                        : RTC_BUILD_QUALITY_MEDIUM);
  }
  std::size_t cellPrimitives = 0;
  for (std::size_t s = 0; s < surfaces.size(); ++s) {
    const TraceSurface& surface = surfaces[s];
    SurfaceBuild& build = builds_[s];
    if (surface.isMesh() || implicit == Implicit::Skipped || candidates[s].cells.empty()) continue;
    try {
      isoGeometries_.push_back(std::make_unique<IsoGeometry>(device.get(), field, bounds, surface.iso, candidates[s].cells,
                                                             candidates[s].macrocellStarts,
                                                             /*grouped=*/quality_ == BvhQuality::Low,
                                                             clipRounds_));
    } catch (const std::bad_alloc&) {
      throw Error(fmt::format("surfaces[{}]", s), fmt::format("out of memory boxing the cells of isovalue {:g} "
                                                              "({} candidate cells)", surface.iso, build.candidateCells));
    }
    candidates[s] = {};  // the geometry keeps what it needs
    IsoGeometry& iso = *isoGeometries_.back();
    build.primitives = iso.primitiveCount();
    cellPrimitives += build.primitives;
    isoOfSurface_[s] = &iso;
    if (flatCells_) iso.boxInWorld(field.worldFromIndex());
    setIdOf(surfaceOfCellGeom_, iso.attachTo(cellScene()), int(s));
  }
  if (implicit == Implicit::Traced && !flatCells_) {
    rtcCommitScene(child_.get());
    // Embree reports running out of memory through the device's error callback.
    device.check(fmt::format("building the cell BVH of {} primitives", cellPrimitives));
    // The instance carries worldFromIndex: callbacks see index-space rays, t stays world distance.
    const Affine w = field.worldFromIndex();
    float transform[12];
    for (int c = 0; c < 3; ++c)
      for (int r = 0; r < 3; ++r) transform[3 * c + r] = float(w.linear.m[r][c]);
    for (int r = 0; r < 3; ++r) transform[9 + r] = float(w.offset[r]);
    RTCGeometry instance = rtcNewGeometry(device.get(), RTC_GEOMETRY_TYPE_INSTANCE);
    rtcSetGeometryInstancedScene(instance, child_.get());
    rtcSetGeometryTransform(instance, 0, RTC_FORMAT_FLOAT3X4_COLUMN_MAJOR, transform);
    rtcCommitGeometry(instance);
    setIdOf(surfaceOfTopGeom_, rtcAttachGeometry(top_.get(), instance), -1);
    rtcReleaseGeometry(instance);
  }
  rtcCommitScene(top_.get());
  device.check(flatCells_ ? fmt::format("building the cell BVH of {} primitives", cellPrimitives)
                          : std::string("building the scene BVH"));
  packetLanes_ = rtcGetDeviceProperty(device.get(), RTC_DEVICE_PROPERTY_NATIVE_RAY16_SUPPORTED) ? 16 : 8;
  bvhBytes_ = uint64_t(std::max<int64_t>(0, device.allocatedBytes() - baseline));
}

EmbreeTracer::~EmbreeTracer() {
  // Scenes first (they reference the geometries), then the geometries.
  top_.reset();
  child_.reset();
}

void EmbreeTracer::initContext(TraceContext& context, const Ray& ray, TraceScratch& scratch) const {
  initTraceContext(context, scratch.counters, &scratch.patches);
  context.hasIndexRay = true;
  context.indexOrigin = indexFromWorld_.point(ray.origin);
  context.indexDirection = indexFromWorld_.vector(ray.direction);
}

TraceHit EmbreeTracer::intersect(const Ray& ray, double tnear, double tfar, TraceScratch& scratch) const {
  TraceContext context;
  initContext(context, ray, scratch);
  RTCRayHit rh{};
  rh.ray.org_x = float(ray.origin.x);
  rh.ray.org_y = float(ray.origin.y);
  rh.ray.org_z = float(ray.origin.z);
  rh.ray.dir_x = float(ray.direction.x);
  rh.ray.dir_y = float(ray.direction.y);
  rh.ray.dir_z = float(ray.direction.z);
  rh.ray.tnear = float(std::max(0.0, tnear));
  rh.ray.tfar = embreeFar(tfar);
  rh.ray.mask = 0xFFFFFFFFu;  // a mask of 0 hits nothing
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  Vec3 gradient;
  if (scratch.hitGradients) context.hitGradients = &gradient, context.hitGradientCount = 1;  // ray id 0
  rtcIntersect1(top_.get(), &context.embree, &rh);
  TraceHit hit;
  writeHit(hit, rh.hit.geomID, rh.hit.instID[0], rh.hit.primID, rh.hit.u, rh.hit.v, rh.ray.tfar,
           scratch.hitGradients ? &gradient : nullptr);
  return hit;
}

void EmbreeTracer::writeHit(TraceHit& hit, unsigned geomId, unsigned instId, unsigned primId, float u, float v,
                            float tfar, const Vec3* gradient) const {
  hit = TraceHit{};  // every field (constant stores: nothing is read back)
  if (geomId == RTC_INVALID_GEOMETRY_ID) return;
  hit.t = tfar;
  // An implicit cell: through the instance, or any top geometry where the cells need none (there
  // are no meshes then).
  if (instId != RTC_INVALID_GEOMETRY_ID || flatCells_) {
    hit.surface = surfaceOfCellGeom_[geomId];
    hit.cell = isoOfSurface_[hit.surface]->cellOfPrimitive(primId);
    if (gradient) hit.hasGradient = true, hit.gradient = *gradient;  // written by the accepting callback
  } else {
    hit.surface = surfaceOfTopGeom_[geomId];
    hit.triangle = primId;
    hit.u = u;
    hit.v = v;
  }
  ISOSPLINE_DCHECK(hit.surface >= 0);
}

template <int K>
void EmbreeTracer::indexRays(const RayPacket& packet, int first, double (*laneRays)[K]) const {
#ifdef ISOSPLINE_TRACER_AVX512
  // Sixteen lanes as vectors (every lane: inactive ones are never read).
  if constexpr (K == 16)
    if (kIndexRaysAvx512) return indexRays16(indexFromWorld_, &packet.rays[std::size_t(first)], laneRays);
#endif
  for (int i = 0; i < K; ++i) {
    if (!packet.active[std::size_t(first + i)]) continue;
    const Ray& ray = packet.rays[std::size_t(first + i)];
    const Vec3 origin = indexFromWorld_.point(ray.origin), direction = indexFromWorld_.vector(ray.direction);
    for (int c = 0; c < 3; ++c) laneRays[c][i] = origin[c], laneRays[3 + c][i] = direction[c];
  }
}

template <int K, typename RayHitK>
void EmbreeTracer::intersectLanes(const RayPacket& packet, int first, PacketHits& hits, TraceScratch& scratch) const {
  TraceContext context;
  initTraceContext(context, scratch.counters, &scratch.patches);
  // Embree's coherent packet traversal: 20% faster on the triangles of every bench dataset, the
  // same hits; but it hands a user geometry's callback every lane that reached the leaf, not only
  // those whose ray meets the cell's box (+40% cell visits on Marschner-Lobb 64^3, 6% slower
  // overall), so scenes with implicit surfaces keep the incoherent traversal (docs/renderer.md,
  // the packets row of "Pipeline").
  if (!hasCells()) context.embree.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  // Each lane's index-space ray in double, by component (TraceContext::laneRays: origin x, y, z,
  // direction x, y, z), found by the cells' callbacks through the ray id (= lane), and where they
  // write the gradients of the roots they accept. Written for the active lanes at least, and not
  // zeroed first (core/lane_vectors.h); nor is the ray packet. They are made only when a cell
  // callback first needs them (TraceContext::pendingLaneRays, below): a mesh-only scene never
  // makes them (3-4% of its render), nor does a packet that reaches no cell (-1% implicit).
  alignas(64) double laneRays[6][K];
  LaneVectors<K> gradients;
  alignas(64) int valid[K];  // rtcIntersect16 wants its mask aligned like the packet
  RayHitK rh;  // RTC_ALIGN(32 or 64) in rtcore_ray.h; every ray field of every lane is set below
  bool any = false;
  for (int i = 0; i < K; ++i) {
    const int lane = first + i;
    const bool active = packet.active[lane];
    valid[i] = active ? -1 : 0;
    // Embree fills the rest of a hit (Ng, u, v, primID) where it sets geomID.
    rh.hit.geomID[i] = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0][i] = RTC_INVALID_GEOMETRY_ID;
    rh.ray.time[i] = 0.0f;
    rh.ray.flags[i] = 0;
    rh.ray.id[i] = unsigned(i);
    rh.ray.mask[i] = 0xFFFFFFFFu;
    if (!active) {  // inactive lanes: zeros (never NaN)
      rh.ray.org_x[i] = rh.ray.org_y[i] = rh.ray.org_z[i] = 0.0f;
      rh.ray.dir_x[i] = rh.ray.dir_y[i] = rh.ray.dir_z[i] = 0.0f;
      rh.ray.tnear[i] = rh.ray.tfar[i] = 0.0f;
      continue;
    }
    any = true;
    const Ray& ray = packet.rays[lane];
    rh.ray.org_x[i] = float(ray.origin.x);
    rh.ray.org_y[i] = float(ray.origin.y);
    rh.ray.org_z[i] = float(ray.origin.z);
    rh.ray.dir_x[i] = float(ray.direction.x);
    rh.ray.dir_y[i] = float(ray.direction.y);
    rh.ray.dir_z[i] = float(ray.direction.z);
    rh.ray.tnear[i] = float(std::max(0.0, packet.tnear[lane]));
    rh.ray.tfar[i] = embreeFar(packet.tfar[lane]);
  }
  if (!any) return;
  // The lane rays are made by the packet's first cell callback, if any (makeLaneRays); `source`
  // outlives the traversal.
  struct LaneRaySource {
    const EmbreeTracer* tracer;
    const RayPacket* packet;
    int first;
    double (*laneRays)[K];
  } source{this, &packet, first, laneRays};
  if (hasCells()) {
    context.laneRays = &laneRays[0][0];
    context.laneCount = K;
    context.pendingLaneRaysSource = &source;
    context.pendingLaneRays = [](void* opaque) {
      const auto& s = *static_cast<const LaneRaySource*>(opaque);
      s.tracer->template indexRays<K>(*s.packet, s.first, s.laneRays);
    };
  }
  if (scratch.hitGradients) context.hitGradients = gradients.v, context.hitGradientCount = K;
  if constexpr (K == 16)
    rtcIntersect16(valid, top_.get(), &context.embree, &rh);
  else
    rtcIntersect8(valid, top_.get(), &context.embree, &rh);
  for (int i = 0; i < K; ++i) {
    if (!packet.active[first + i]) continue;
    writeHit(hits[first + i], rh.hit.geomID[i], rh.hit.instID[0][i], rh.hit.primID[i], rh.hit.u[i], rh.hit.v[i],
             rh.ray.tfar[i], scratch.hitGradients ? &gradients.v[i] : nullptr);
  }
}

void EmbreeTracer::intersectPacket(const RayPacket& packet, PacketHits& hits, TraceScratch& scratch) const {
  static_assert(kPacketWidth == 16);
  if (packetLanes_ == 16) return intersectLanes<16, RTCRayHit16>(packet, 0, hits, scratch);
  intersectLanes<8, RTCRayHit8>(packet, 0, hits, scratch);  // the block's upper 4x2 pixels
  intersectLanes<8, RTCRayHit8>(packet, 8, hits, scratch);  // and its lower ones
}

bool EmbreeTracer::occluded(const Ray& ray, double tfar, TraceScratch& scratch) const {
  TraceContext context;
  initContext(context, ray, scratch);
  RTCRay r{};
  r.org_x = float(ray.origin.x);
  r.org_y = float(ray.origin.y);
  r.org_z = float(ray.origin.z);
  r.dir_x = float(ray.direction.x);
  r.dir_y = float(ray.direction.y);
  r.dir_z = float(ray.direction.z);
  r.tnear = 0.0f;
  r.tfar = embreeFar(tfar);
  r.mask = 0xFFFFFFFFu;
  rtcOccluded1(top_.get(), &context.embree, &r);
  return r.tfar < 0;  // Embree 3 sets tfar to -inf on occlusion
}

}  // namespace isospline
