// The renderer (issue 5): isovalue-independent state (volume, spline field, cell bounds) built once;
// per-isovalue state (active cells as Embree user geometry, marching-cubes meshes, BVH) rebuilt by
// setSurfaces; rendering in 16x16 tiles over TBB, deterministic for any thread count.
#include "isospline/render/renderer.h"

#include <sys/resource.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <mutex>
#include <sstream>

#include "isospline/render/camera.h"
#include "isospline/field/cell_bounds.h"
#include "isospline/trace/embree_scene.h"
#include "isospline/core/error.h"
#include "isospline/trace/grid_traversal.h"
#include "isospline/trace/hit.h"
#include "isospline/trace/iso_geometry.h"
#include "isospline/mesh/marching_cubes.h"
#include "isospline/trace/root_find.h"
#include "isospline/scene/scene_io.h"
#include "isospline/render/shading.h"
#include "isospline/render/surface.h"

namespace isospline {

namespace {

constexpr int kTileSize = 16;
constexpr int kMaxLayers = 64;            // translucent layers composited per ray at most
constexpr double kOpaqueCoverage = 0.999;  // stop compositing once this little light gets through
constexpr double kInf = std::numeric_limits<double>::infinity();

using Clock = std::chrono::steady_clock;
double secondsSince(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

uint64_t peakRssBytes() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return uint64_t(usage.ru_maxrss) * 1024u;  // Linux reports kilobytes
}

// One traced segment's per-thread tallies.
struct ThreadTally {
  TraceCounters trace;
  PatchCache patches;  // this thread's recent cell patches, for the callbacks
  std::vector<LightSample> lights;  // shade()'s per-hit light list, reused (no allocation per hit)
  uint64_t rays = 0;
};

}  // namespace

struct Renderer::Impl {
  struct Surface {
    SurfaceDesc desc;
    std::unique_ptr<IsoGeometry> iso;   // implicit
    std::shared_ptr<const TriangleMesh> mesh;  // mesh: extracted by build, or the caller's
    std::vector<float> vertexBuffer;     // mesh vertices padded for Embree's 16-byte loads
    std::unique_ptr<ActiveCellMask> mask;  // implicit, accel dda | march
  };

  SceneDesc scene;
  std::shared_ptr<const Volume> volume;
  std::unique_ptr<SplineField> field;
  std::unique_ptr<CellBounds> bounds;
  std::unique_ptr<SplineCellField> cellField;  // the reference traversals' view of the field
  Affine indexFromWorld;
  EmbreeDevice device;
  std::vector<Surface> surfaces;
  EmbreeScene child, top;  // index-space implicit surfaces; world with the instance and meshes
  std::vector<int> surfaceOfChildGeom, surfaceOfTopGeom;
  double buildSeconds = 0;
  uint64_t activeCells = 0;
  uint64_t bvhBytes = 0;

  int arenaThreads() const { return scene.threads > 0 ? scene.threads : tbb::task_arena::automatic; }

  void build(const std::vector<SurfaceDesc>& descs, const std::vector<std::shared_ptr<const TriangleMesh>>& meshes);
  PreliminaryHit intersect(const Ray& ray, double tnear, double tfar, ThreadTally& tally) const;
  bool occluded(const Vec3& origin, const Vec3& direction, double tfar, ThreadTally& tally) const;
  // accel dda | march: the reference traversals over every implicit surface, closest below tfar.
  void intersectGrid(const Ray& ray, double tnear, double tfar, ThreadTally& tally, PreliminaryHit& hit) const;
  bool occludedGrid(const Vec3& origin, const Vec3& direction, double tfar, ThreadTally& tally) const;
  int surfaceOf(const PreliminaryHit& hit) const {
    if (hit.instId == kGridTraversalId) return int(hit.geomId);
    return hit.instId != kInvalidId ? surfaceOfChildGeom[hit.geomId] : surfaceOfTopGeom[hit.geomId];
  }
  SurfaceHit resolve(const Ray& ray, const PreliminaryHit& hit) const;
  void setIndexRay(TraceContext& context, const Vec3& origin, const Vec3& direction) const {
    context.hasIndexRay = true;
    context.indexOrigin = indexFromWorld.point(origin);
    context.indexDirection = indexFromWorld.vector(direction);
  }
  bool clipSegment(const Ray& ray, double& t0, double& t1) const;
  Vec3 shade(const Ray& ray, const SurfaceHit& hit, int x, int y, int sample, int layer, ThreadTally& tally) const;
  // Front-to-back compositing along one ray: linear RGB over the background, and the coverage.
  // `firstOpaque` receives the AOV hit (the first opaque one, else the first); without `shadeHits`
  // the walk only finds it (the unjittered AOV ray at spp > 1), and the colour is not computed.
  std::pair<Vec3, double> radiance(const Ray& ray, int x, int y, int sample, ThreadTally& tally,
                                   SurfaceHit* firstOpaque, bool shadeHits = true) const;
};

void Renderer::Impl::build(const std::vector<SurfaceDesc>& descs,
                           const std::vector<std::shared_ptr<const TriangleMesh>>& meshes) {
  // Release the old per-isovalue state first, so the memory monitor sees only the new BVH.
  top.reset();
  child.reset();
  surfaces.clear();
  surfaceOfChildGeom.clear();
  surfaceOfTopGeom.clear();
  const auto start = Clock::now();
  const int64_t baseline = device.allocatedBytes();
  activeCells = 0;

  tbb::task_arena arena(arenaThreads());
  arena.execute([&] {
    // Robust: rays along shared cell faces; compact: the BVH of ~10^6 user primitives is the
    // largest allocation of a render (issue target <= 100 B per active cell).
    child = EmbreeScene(device, RTCSceneFlags(RTC_SCENE_FLAG_ROBUST | RTC_SCENE_FLAG_COMPACT));
    top = EmbreeScene(device, RTC_SCENE_FLAG_NONE);
    // The samples' range, for the warnings only (a pass over every sample: not on every build).
    auto sampleRange = [&] {
      const auto [lo, hi] = volume->valueRange();
      std::ostringstream text;
      text << "samples " << lo << " .. " << hi;
      return text.str();
    };
    surfaces.resize(descs.size());
    for (std::size_t s = 0; s < descs.size(); ++s) {
      Surface& surface = surfaces[s];
      surface.desc = descs[s];
      const double iso = surface.desc.iso;
      if (!std::isfinite(iso)) throw Error("surfaces[" + std::to_string(s) + "].iso", "must be finite");
      if (!(surface.desc.opacity > 0 && surface.desc.opacity <= 1))
        throw Error("surfaces[" + std::to_string(s) + "].opacity", "must lie in (0, 1]");
      if (surface.desc.geometry == SurfaceGeometry::Implicit) {
        std::vector<uint32_t> cells = bounds->activeCells(iso);
        if (cells.empty()) {
          std::ostringstream message;
          message << "surface " << s << ": isovalue " << iso << " lies outside the field's range ("
                  << sampleRange() << "); it renders as background";
          warn(message.str());
          continue;
        }
        if (scene.accel != Accel::Embree) {
          // The reference traversals walk every candidate cell themselves: no clip, no BVH. With
          // the inactive cells' signs, so the march skips evaluating f there (its masked
          // overloads: the same samples and hits, as Open VKL skips empty macrocells).
          surface.mask = std::make_unique<ActiveCellMask>(*bounds, cells, iso);
          activeCells += cells.size();
          continue;
        }
        surface.iso = std::make_unique<IsoGeometry>(device.get(), *field, *bounds, iso, cells);
        activeCells += surface.iso->primitiveCount();
        if (surface.iso->primitiveCount() == 0) {
          // Rare: the Bezier ranges hold iso but the clip proves no patch reaches it.
          std::ostringstream message;
          message << "surface " << s << ": no cell crosses isovalue " << iso << "; it renders as background";
          warn(message.str());
        }
        const unsigned id = surface.iso->attachTo(child.get());
        surfaceOfChildGeom.resize(std::max<std::size_t>(surfaceOfChildGeom.size(), id + 1), -1);
        surfaceOfChildGeom[id] = int(s);
      } else {
        surface.mesh = s < meshes.size() && meshes[s]
                           ? meshes[s]
                           : std::make_shared<const TriangleMesh>(marchingCubesField(*field, *bounds, iso, scene.mesh));
        const TriangleMesh& mesh = *surface.mesh;
        if (mesh.triangles.empty()) {
          std::ostringstream message;
          message << "surface " << s << ": the mesh for isovalue " << iso << " is empty (" << sampleRange()
                  << "); it renders as background";
          warn(message.str());
          continue;
        }
        surface.vertexBuffer.resize(3 * mesh.vertices.size() + 1);  // +1: Embree reads 16 bytes per vertex
        for (std::size_t v = 0; v < mesh.vertices.size(); ++v)
          for (int k = 0; k < 3; ++k) surface.vertexBuffer[3 * v + k] = mesh.vertices[v][k];
        RTCGeometry geometry = rtcNewGeometry(device.get(), RTC_GEOMETRY_TYPE_TRIANGLE);
        rtcSetSharedGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                   surface.vertexBuffer.data(), 0, 3 * sizeof(float), mesh.vertices.size());
        // (Embree only reads a shared index buffer; the mesh may be the caller's const one.)
        rtcSetSharedGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                   const_cast<std::array<uint32_t, 3>*>(mesh.triangles.data()), 0,
                                   3 * sizeof(uint32_t), mesh.triangles.size());
        rtcCommitGeometry(geometry);
        const unsigned id = rtcAttachGeometry(top.get(), geometry);
        rtcReleaseGeometry(geometry);
        surfaceOfTopGeom.resize(std::max<std::size_t>(surfaceOfTopGeom.size(), id + 1), -1);
        surfaceOfTopGeom[id] = int(s);
      }
    }
    if (scene.accel == Accel::Embree) rtcCommitScene(child.get());
    device.check("building the cell BVH");
    // The instance carries worldFromIndex: callbacks see index-space rays, t stays world distance.
    // The reference paths (accel dda | march) traverse the cells themselves: no instance then.
    if (scene.accel == Accel::Embree) {
      const Affine w = field->worldFromIndex();
      float transform[12];
      for (int c = 0; c < 3; ++c)
        for (int r = 0; r < 3; ++r) transform[3 * c + r] = float(w.linear.m[r][c]);
      for (int r = 0; r < 3; ++r) transform[9 + r] = float(w.offset[r]);
      RTCGeometry instance = rtcNewGeometry(device.get(), RTC_GEOMETRY_TYPE_INSTANCE);
      rtcSetGeometryInstancedScene(instance, child.get());
      rtcSetGeometryTransform(instance, 0, RTC_FORMAT_FLOAT3X4_COLUMN_MAJOR, transform);
      rtcCommitGeometry(instance);
      const unsigned instanceId = rtcAttachGeometry(top.get(), instance);
      rtcReleaseGeometry(instance);
      surfaceOfTopGeom.resize(std::max<std::size_t>(surfaceOfTopGeom.size(), instanceId + 1), -1);
    }
    rtcCommitScene(top.get());
    device.check("building the scene BVH");
  });
  buildSeconds = secondsSince(start);
  bvhBytes = uint64_t(std::max<int64_t>(0, device.allocatedBytes() - baseline));
}

PreliminaryHit Renderer::Impl::intersect(const Ray& ray, double tnear, double tfar, ThreadTally& tally) const {
  ++tally.rays;
  TraceContext context;
  initTraceContext(context, tally.trace, &tally.patches);
  setIndexRay(context, ray.origin, ray.direction);
  RTCRayHit rh{};
  rh.ray.org_x = float(ray.origin.x);
  rh.ray.org_y = float(ray.origin.y);
  rh.ray.org_z = float(ray.origin.z);
  rh.ray.dir_x = float(ray.direction.x);
  rh.ray.dir_y = float(ray.direction.y);
  rh.ray.dir_z = float(ray.direction.z);
  rh.ray.tnear = float(std::max(0.0, tnear));
  rh.ray.tfar = tfar == kInf ? std::numeric_limits<float>::infinity() : float(tfar);
  rh.ray.mask = 0xFFFFFFFFu;  // a mask of 0 hits nothing
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(top.get(), &context.embree, &rh);
  PreliminaryHit hit;
  if (rh.hit.geomID != RTC_INVALID_GEOMETRY_ID) {
    hit.t = rh.ray.tfar;
    hit.geomId = rh.hit.geomID;
    hit.primId = rh.hit.primID;
    hit.instId = rh.hit.instID[0];
    hit.u = rh.hit.u;
    hit.v = rh.hit.v;
  }
  if (scene.accel != Accel::Embree) intersectGrid(ray, std::max(0.0, tnear), std::min(tfar, hit.t), tally, hit);
  return hit;
}

void Renderer::Impl::intersectGrid(const Ray& ray, double tnear, double tfar, ThreadTally& tally,
                                   PreliminaryHit& hit) const {
  // The same index-space ray the instance gives the callbacks, in double: t stays world distance.
  const Vec3 o = indexFromWorld.point(ray.origin), d = indexFromWorld.vector(ray.direction);
  for (std::size_t s = 0; s < surfaces.size(); ++s) {
    if (!surfaces[s].mask) continue;
    TraversalStats stats;
    const std::optional<GridHit> g =
        scene.accel == Accel::Dda ? intersectDda(*cellField, *surfaces[s].mask, o, d, tnear, tfar, stats)
                                  : intersectMarch(*cellField, *surfaces[s].mask, o, d, tnear, tfar, stats);
    tally.trace.callbacks += stats.cellsTested;  // the DDA's per-cell visits
    tally.trace.rootIterations += stats.roots.iterations + stats.samples;
    if (g && g->t <= tfar) {
      ++tally.trace.roots;
      tfar = g->t;
      hit = PreliminaryHit{};
      hit.t = g->t;
      hit.geomId = unsigned(s);
      hit.instId = kGridTraversalId;
      hit.cell = g->cell;
    }
  }
}

bool Renderer::Impl::occludedGrid(const Vec3& origin, const Vec3& direction, double tfar, ThreadTally& tally) const {
  const Vec3 o = indexFromWorld.point(origin), d = indexFromWorld.vector(direction);
  for (const Surface& surface : surfaces) {
    if (!surface.mask) continue;
    TraversalStats stats;
    const bool blocked = scene.accel == Accel::Dda
                             ? occludedDda(*cellField, *surface.mask, o, d, 0.0, tfar, stats)
                             : occludedMarch(*cellField, *surface.mask, o, d, 0.0, tfar, stats);
    tally.trace.callbacks += stats.cellsTested;  // the DDA's per-cell visits
    tally.trace.rootIterations += stats.roots.iterations + stats.samples;
    if (blocked) return true;
  }
  return false;
}

bool Renderer::Impl::occluded(const Vec3& origin, const Vec3& direction, double tfar, ThreadTally& tally) const {
  ++tally.rays;
  TraceContext context;
  initTraceContext(context, tally.trace, &tally.patches);
  setIndexRay(context, origin, direction);
  RTCRay r{};
  r.org_x = float(origin.x);
  r.org_y = float(origin.y);
  r.org_z = float(origin.z);
  r.dir_x = float(direction.x);
  r.dir_y = float(direction.y);
  r.dir_z = float(direction.z);
  r.tnear = 0.0f;
  r.tfar = tfar == kInf ? std::numeric_limits<float>::infinity() : float(tfar);
  r.mask = 0xFFFFFFFFu;
  rtcOccluded1(top.get(), &context.embree, &r);
  if (r.tfar < 0) return true;  // Embree 3 sets tfar to -inf on occlusion
  return scene.accel != Accel::Embree && occludedGrid(origin, direction, tfar, tally);
}

SurfaceHit Renderer::Impl::resolve(const Ray& ray, const PreliminaryHit& hit) const {
  const int s = surfaceOf(hit);
  const Surface& surface = surfaces[s];
  if (hit.instId == kGridTraversalId) return implicitSurfaceHit(*field, scene.normals, ray, hit.t, s, hit.cell);
  if (surface.iso)
    return implicitSurfaceHit(*field, scene.normals, ray, hit.t, s, surface.iso->cellOfPrimitive(hit.primId));
  return meshSurfaceHit(*surface.mesh, scene.mesh.smoothNormals, *field, ray, hit.t, hit.primId, hit.u, hit.v, s);
}

bool Renderer::Impl::clipSegment(const Ray& ray, double& t0, double& t1) const {
  if (scene.clip.box && !clipToBox(ray.origin, ray.direction, (*scene.clip.box)[0], (*scene.clip.box)[1], t0, t1))
    return false;
  for (const auto& plane : scene.clip.planes) {
    // Keep n.(o + t d) + dist >= 0: a half-line in t.
    const Vec3 n{plane[0], plane[1], plane[2]};
    const double at0 = dot(n, ray.origin) + plane[3], slope = dot(n, ray.direction);
    if (slope == 0) {
      if (at0 < 0) return false;
    } else if (slope > 0) {
      t0 = std::max(t0, -at0 / slope);
    } else {
      t1 = std::min(t1, -at0 / slope);
    }
  }
  return t0 <= t1;
}

Vec3 Renderer::Impl::shade(const Ray& ray, const SurfaceHit& hit, int x, int y, int sample, int layer,
                           ThreadTally& tally) const {
  const Vec3 origin = hit.position + hit.normal * hit.epsilon;  // the viewer's side of the surface
  std::vector<LightSample>& lights = tally.lights;
  lights.clear();
  for (const LightDesc& light : scene.lights) {
    LightSample ls;
    ls.toLight = directionToLight(light, ray.direction);
    ls.radiance = light.color * light.intensity;
    // A headlight sits at the eye: the path back along the primary ray is unoccluded by definition.
    if (scene.shadows && light.type == LightType::Directional && dot(ls.toLight, hit.normal) > 0)
      ls.visibility = occluded(origin, ls.toLight, kInf, tally) ? 0.0 : 1.0;
    lights.push_back(ls);
  }
  double ao = 1.0;
  const int aoSamples = scene.ambientOcclusion.samples;
  if (aoSamples > 0) {
    int open = 0;
    for (int k = 0; k < aoSamples; ++k) {
      const int dim = 2 + 2 * (k + aoSamples * layer);
      const Vec3 dir = cosineHemisphere(hit.normal, pixelRandom(x, y, sample, dim), pixelRandom(x, y, sample, dim + 1));
      if (!occluded(origin, dir, scene.ambientOcclusion.radius, tally)) ++open;
    }
    ao = double(open) / aoSamples;
  }
  return blinnPhong(hit.normal, -ray.direction, surfaces[hit.surface].desc.color, lights, ao);
}

std::pair<Vec3, double> Renderer::Impl::radiance(const Ray& ray, int x, int y, int sample, ThreadTally& tally,
                                                 SurfaceHit* firstOpaque, bool shadeHits) const {
  Vec3 color{0, 0, 0};
  double coverage = 0;
  double t0 = 0, t1 = kInf;
  bool haveAov = false;
  if (clipSegment(ray, t0, t1)) {
    for (int layer = 0; layer < kMaxLayers; ++layer) {
      const PreliminaryHit pre = intersect(ray, t0, t1, tally);
      if (!pre.valid()) break;
      const SurfaceHit hit = resolve(ray, pre);
      const double opacity = surfaces[hit.surface].desc.opacity;
      if (firstOpaque && !haveAov && (opacity >= 1 || layer == 0)) {
        *firstOpaque = hit;  // the first hit stands in until an opaque one comes
        haveAov = opacity >= 1;
      }
      if (shadeHits) color += shade(ray, hit, x, y, sample, layer, tally) * ((1 - coverage) * opacity);
      coverage += (1 - coverage) * opacity;
      if (opacity >= 1 || coverage >= kOpaqueCoverage) break;
      t0 = hit.t + hit.epsilon;  // the next intersection starts just past this one
    }
  }
  color += scene.background * (1 - coverage);
  return {color, coverage};
}

Renderer::Renderer(const SceneDesc& scene) : Renderer(scene, nullptr) {}

Renderer::Renderer(const SceneDesc& scene, std::shared_ptr<const Volume> volume) : impl_(std::make_unique<Impl>()) {
  Impl& r = *impl_;
  r.scene = scene;
  if (scene.image.width <= 0 || scene.image.height <= 0) throw Error("image", "width and height must be positive");
  if (scene.image.samplesPerPixel < 1) throw Error("image.samples", "must be at least 1");
  if (scene.threads < 0) throw Error("threads", "must be 0 (all cores) or positive");
  r.volume = volume ? std::move(volume) : loadSceneVolume(scene);
  r.volume->validate();
  r.volume->requireCells("rendering");
  tbb::task_arena arena(r.arenaThreads());
  arena.execute([&] {
    r.field = std::make_unique<SplineField>(r.volume, scene.volume.reconstruction, scene.volume.boundary);
    r.bounds = std::make_unique<CellBounds>(*r.field);
  });
  r.cellField = std::make_unique<SplineCellField>(*r.field);
  r.indexFromWorld = r.volume->indexFromWorld();
  setSurfaces(scene.surfaces);
}

Renderer::~Renderer() = default;

void Renderer::setSurfaces(const std::vector<SurfaceDesc>& surfaces) { setSurfaces(surfaces, {}); }

void Renderer::setSurfaces(const std::vector<SurfaceDesc>& surfaces,
                           const std::vector<std::shared_ptr<const TriangleMesh>>& meshes) {
  impl_->scene.surfaces = surfaces;
  impl_->build(surfaces, meshes);
}

const SceneDesc& Renderer::scene() const { return impl_->scene; }
const SplineField& Renderer::field() const { return *impl_->field; }
const CellBounds& Renderer::bounds() const { return *impl_->bounds; }

RenderResult Renderer::render(const ProgressCallback& progress) {
  const Impl& r = *impl_;
  const int width = r.scene.image.width, height = r.scene.image.height;
  const int spp = r.scene.image.samplesPerPixel;
  const Camera camera(r.scene.camera, width, height, r.volume->worldBounds());

  RenderResult result;
  RenderImage& image = result.image;
  image.width = width;
  image.height = height;
  const std::size_t pixels = std::size_t(width) * height;
  image.rgba.assign(4 * pixels, 0.0f);
  image.depth.assign(pixels, std::numeric_limits<float>::infinity());
  image.normal.assign(3 * pixels, 0.0f);
  image.position.assign(3 * pixels, 0.0f);
  image.cell.assign(3 * pixels, -1);

  const int tilesX = (width + kTileSize - 1) / kTileSize, tilesY = (height + kTileSize - 1) / kTileSize;
  const int tiles = tilesX * tilesY;
  tbb::enumerable_thread_specific<ThreadTally> tallies;
  std::atomic<int> tilesDone{0};
  std::mutex progressMutex;

  const auto start = Clock::now();
  tbb::task_arena arena(r.arenaThreads());
  arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<int>(0, tiles, 1), [&](const tbb::blocked_range<int>& range) {
      ScopedFlushDenormals ftz;
      ThreadTally& tally = tallies.local();
      for (int tile = range.begin(); tile < range.end(); ++tile) {
        const int x0 = (tile % tilesX) * kTileSize, y0 = (tile / tilesX) * kTileSize;
        const int x1 = std::min(width, x0 + kTileSize), y1 = std::min(height, y0 + kTileSize);
        for (int y = y0; y < y1; ++y)
          for (int x = x0; x < x1; ++x) {
            Vec3 sum{0, 0, 0};
            double coverage = 0;
            SurfaceHit aov;
            for (int s = 0; s < spp; ++s) {
              const auto [px, py] = pixelSample(x, y, s, spp);
              const auto [c, a] = r.radiance(camera.generate(px, py), x, y, s, tally, spp == 1 ? &aov : nullptr);
              sum += c;
              coverage += a;
            }
            // AOVs come from the unjittered pixel-centre ray whatever the sample count.
            if (spp > 1) r.radiance(camera.generate(x + 0.5, y + 0.5), x, y, 0, tally, &aov, false);
            const std::size_t p = std::size_t(y) * width + x;
            for (int k = 0; k < 3; ++k) image.rgba[4 * p + k] = float(sum[k] / spp);
            image.rgba[4 * p + 3] = float(coverage / spp);
            if (aov.surface >= 0) {
              image.depth[p] = float(aov.t);
              for (int k = 0; k < 3; ++k) {
                image.normal[3 * p + k] = float(aov.normal[k]);
                image.position[3 * p + k] = float(aov.position[k]);
                image.cell[3 * p + k] = aov.cell[k];
              }
            }
          }
        const int done = tilesDone.fetch_add(1) + 1;  // once per tile, not per ray
        if (progress) {
          std::lock_guard lock(progressMutex);
          progress(done, tiles);
        }
      }
    });
  });
  RenderStats& stats = result.stats;
  stats.renderSeconds = secondsSince(start);
  for (const ThreadTally& t : tallies) {
    stats.rays += t.rays;
    stats.callbacks += t.trace.callbacks;
    stats.roots += t.trace.roots;
    stats.rootIterations += t.trace.rootIterations;
  }
  stats.raysPerSecond = stats.renderSeconds > 0 ? double(stats.rays) / stats.renderSeconds : 0.0;
  stats.buildSeconds = r.buildSeconds;
  stats.activeCells = r.activeCells;
  stats.bvhBytes = r.bvhBytes;
  stats.peakRssBytes = peakRssBytes();
  return result;
}

}  // namespace isospline
