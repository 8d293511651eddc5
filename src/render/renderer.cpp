// The integrator: isovalue-independent state (volume, spline field, cell bounds) built once;
// per-isovalue state (marching-cubes meshes, the tracer with its active cells and BVH) rebuilt by
// setSurfaces; rendering in 16x16 tiles over TBB, deterministic for any thread count. Rays go
// through the Tracer interface only (trace/tracer.h): no branch here on the acceleration path.
#include "isospline/render/renderer.h"

#include <sys/resource.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <limits>
#include <mutex>
#include <sstream>

#include <fmt/format.h>

#include "isospline/core/error.h"
#include "isospline/core/timer.h"
#include "isospline/field/cell_bounds.h"
#include "isospline/mesh/marching_cubes.h"
#include "isospline/render/camera.h"
#include "isospline/render/shading.h"
#include "isospline/render/surface.h"
#include "isospline/scene/scene_volume.h"
#include "isospline/trace/embree_scene.h"
#include "isospline/trace/embree_tracer.h"
#include "isospline/trace/grid_tracer.h"
#include "isospline/trace/root_find.h"
#include "isospline/trace/tracer.h"

namespace isospline {

namespace {

constexpr int kTileSize = 16;
constexpr int kMaxLayers = 64;            // translucent layers composited per ray at most
constexpr double kOpaqueCoverage = 0.999;  // stop compositing once this little light gets through
constexpr double kInf = std::numeric_limits<double>::infinity();

// What the scene parser checks too, for scenes built in code.
void checkSurfaces(const std::vector<SurfaceDesc>& descs) {
  for (std::size_t s = 0; s < descs.size(); ++s) {
    if (!std::isfinite(descs[s].iso)) throw Error(fmt::format("surfaces[{}].iso", s), "must be finite");
    if (!(descs[s].opacity > 0 && descs[s].opacity <= 1))
      throw Error(fmt::format("surfaces[{}].opacity", s), "must lie in (0, 1]");
  }
}


uint64_t peakRssBytes() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return uint64_t(usage.ru_maxrss) * 1024u;  // Linux reports kilobytes
}

// A primary packet covers a 4x4 block of pixels (kPacketWidth rays); 16x16 tiles hold 16 blocks.
// (4x4 rather than 8x2: 1-3% faster for both geometries at 16 lanes, 1024^2.)
constexpr int kBlockWidth = 4, kBlockHeight = 4;
static_assert(kBlockWidth * kBlockHeight == kPacketWidth && kTileSize % kBlockWidth == 0 &&
              kTileSize % kBlockHeight == 0);

// What a pixel's samples add up to while its block is rendered.
struct PixelAccumulator {
  int x = 0, y = 0;
  Vec3 sum{0, 0, 0};
  double coverage = 0;
  SurfaceHit aov;  // the first opaque hit of the AOV ray (surface -1: none)
  bool aovOpaque = false;
};

// One render's per-thread tallies and scratch.
struct ThreadTally {
  TraceScratch scratch;             // the tracer's counters and this thread's recent cell patches
  std::vector<LightSample> lights;  // shade()'s per-hit light list, reused (no allocation per hit)
  uint64_t rays = 0;
};

}  // namespace

struct Renderer::Impl {
  struct Surface {
    SurfaceDesc desc;
    std::shared_ptr<const TriangleMesh> mesh;  // mesh surfaces: extracted by build, or the caller's
  };

  SceneDesc scene;
  std::shared_ptr<const Volume> volume;
  std::unique_ptr<SplineField> field;
  std::unique_ptr<CellBounds> bounds;
  EmbreeDevice device;
  std::vector<Surface> surfaces;
  std::unique_ptr<Tracer> tracer;
  StageCallback onStage;
  BvhQuality autoBvhQuality = BvhQuality::Medium;  // RendererOptions::autoBvhQuality
  bool clippedCellBoxes = true;  // the last build's (EmbreeTracer::clippedBoxes)
  int packetLanes = 0;           // the last build's (EmbreeTracer::packetLanes); 0: not Embree
  BvhQuality cellBvhQuality = BvhQuality::Medium;  // the current cell BVH's, as built
  // Setup work done since the last build, charged to the next one: each build's stats then say
  // what reaching that state cost (a second isovalue on the same field costs no load again).
  double pendingLoadSeconds = 0, pendingPrefilterSeconds = 0, pendingMacrocellSeconds = 0;
  double loadSeconds = 0, prefilterSeconds = 0;   // charged to the current surfaces
  double boundsSeconds = 0, buildSeconds = 0;     // of the current surfaces
  uint64_t macrocellsComputed = 0, macrocellsReused = 0;
  uint64_t activeCells = 0;

  void beginStage(const std::string& name) const {
    if (onStage) onStage(name);
  }
  int arenaThreads() const { return scene.threads > 0 ? scene.threads : tbb::task_arena::automatic; }

  // The field from the volume's samples, or with `slices` from those (the volume then is a header).
  void buildField(SampleUse use = SampleUse::Keep, const SliceSource* slices = nullptr);
  void build(const std::vector<SurfaceDesc>& descs, const std::vector<std::shared_ptr<const TriangleMesh>>& meshes);
  std::unique_ptr<Tracer> makeTracer(const std::vector<TraceSurface>& traced) const;
  void warnAboutEmptySurfaces() const;
  TraceHit intersect(const Ray& ray, double tnear, double tfar, ThreadTally& tally) const {
    ++tally.rays;
    return tracer->intersect(ray, tnear, tfar, tally.scratch);
  }
  bool occluded(const Vec3& origin, const Vec3& direction, double tfar, ThreadTally& tally) const {
    ++tally.rays;
    return tracer->occluded(Ray{origin, direction}, tfar, tally.scratch);
  }
  SurfaceHit resolve(const Ray& ray, const TraceHit& hit, ThreadTally& tally) const {
    const Surface& surface = surfaces[hit.surface];
    if (surface.mesh)
      return meshSurfaceHit(*surface.mesh, scene.mesh.smoothNormals, *field, ray, hit.t, hit.triangle, hit.u, hit.v,
                            hit.surface);
    return implicitSurfaceHit(*field, scene.normals, ray, hit.t, hit.surface, hit.cell, &tally.scratch.patches,
                              hit.hasGradient ? &hit.gradient : nullptr);
  }
  bool clipSegment(const Ray& ray, double& t0, double& t1) const;
  // The part [t0, t1] of a camera ray that is traced: the clip box and planes, and with `brick`
  // the brick's owned box. False: nothing of the ray is traced.
  bool primarySegment(const Ray& ray, const BrickFrame* brick, double& t0, double& t1) const;
  Vec3 shade(const Ray& ray, const SurfaceHit& hit, int x, int y, int sample, int layer, ThreadTally& tally) const;
  // Front-to-back compositing along one camera ray: linear RGB over the background, and the
  // coverage. `first` is the closest hit on [t0, t1] (primarySegment), traced alone or in a
  // packet; later layers are traced here. `firstOpaque` receives the AOV hit (the first opaque
  // one, else the first); without `shadeHits` the walk only finds it (the unjittered AOV ray at
  // spp > 1), and the colour is not computed. With `brick` no background is added; `aovOpaque`
  // then says whether *firstOpaque is an opaque hit. The colour and coverage are added to
  // `colorSum` and `coverageSum` (a pixel's sums): returned, their copy loaded 16 bytes over the
  // 8-byte stores that had just written them, and waited for those to retire.
  void composite(const Ray& ray, double t0, double t1, TraceHit first, int x, int y, int sample, ThreadTally& tally,
                 SurfaceHit* firstOpaque, bool shadeHits, const BrickFrame* brick, bool* aovOpaque, Vec3& colorSum,
                 double& coverageSum) const;
};

void Renderer::Impl::buildField(SampleUse use, const SliceSource* slices) {
  tracer.reset();
  bounds.reset();
  field.reset();
  tbb::task_arena arena(arenaThreads());
  arena.execute([&] {
    const bool interpolating = scene.volume.reconstruction == Reconstruction::BSplineInterp;
    const std::string prefilterStage = slices ? (interpolating ? "reading and prefiltering" : "reading the samples")
                                              : (interpolating ? "prefiltering" : "copying samples");
    beginStage(prefilterStage);
    Stopwatch watch;
    // Allocations that fail say which stage and which volume they were for.
    const auto outOfMemory = [&](const std::string& stage) {
      const Dims& d = volume->dims;
      return Error(volume->source.empty() ? std::string("volume") : volume->source,
                   fmt::format("out of memory {} the {}x{}x{} volume", stage, d[0], d[1], d[2]));
    };
    try {
      field = slices ? std::make_unique<SplineField>(volume, *slices, scene.volume.reconstruction, scene.volume.boundary)
                     : std::make_unique<SplineField>(volume, scene.volume.reconstruction, scene.volume.boundary, use);
    } catch (const std::bad_alloc&) {
      throw outOfMemory(interpolating ? "prefiltering" : "copying the samples of");
    }
    pendingPrefilterSeconds += watch.seconds();
    beginStage("bounding macrocells");
    watch.restart();
    try {
      bounds = std::make_unique<CellBounds>(*field);
    } catch (const std::bad_alloc&) {
      throw outOfMemory("bounding the macrocells of");
    }
    pendingMacrocellSeconds += watch.seconds();
  });
}

// The one place the accel setting matters: which traversal answers the integrator's rays.
std::unique_ptr<Tracer> Renderer::Impl::makeTracer(const std::vector<TraceSurface>& traced) const {
  if (scene.accel == Accel::Embree) {
    const BvhQuality quality = scene.bvhQuality == BvhQuality::Auto ? autoBvhQuality : scene.bvhQuality;
    // The rays of one frame at the scene's size, for an "auto" that weighs build against traversal.
    const uint64_t primaryRays =
        uint64_t(scene.image.width) * uint64_t(scene.image.height) * uint64_t(scene.image.samplesPerPixel);
    return std::make_unique<EmbreeTracer>(device, *field, *bounds, traced, EmbreeTracer::Implicit::Traced, quality,
                                          primaryRays);
  }
  // The reference traversals walk the implicit surfaces; meshes still go through Embree triangles.
  const GridTraversal traversal = scene.accel == Accel::Dda ? GridTraversal::Dda : GridTraversal::March;
  std::vector<std::unique_ptr<Tracer>> parts;
  parts.push_back(std::make_unique<EmbreeTracer>(device, *field, *bounds, traced, EmbreeTracer::Implicit::Skipped));
  parts.push_back(std::make_unique<GridTracer>(traversal, *field, *bounds, traced));
  return std::make_unique<ClosestHitTracer>(std::move(parts));
}

void Renderer::Impl::build(const std::vector<SurfaceDesc>& descs,
                           const std::vector<std::shared_ptr<const TriangleMesh>>& meshes) {
  // Release the old per-isovalue state first, so the memory monitor sees only the new BVH.
  tracer.reset();
  surfaces.clear();
  const Stopwatch watch;
  activeCells = 0;

  checkSurfaces(descs);
  beginStage("building surfaces");
  tbb::task_arena arena(arenaThreads());
  arena.execute([&] {
    surfaces.resize(descs.size());
    std::vector<TraceSurface> traced(descs.size());
    for (std::size_t s = 0; s < descs.size(); ++s) {
      Surface& surface = surfaces[s];
      surface.desc = descs[s];
      traced[s].iso = surface.desc.iso;
      if (surface.desc.geometry == SurfaceGeometry::Mesh) {
        surface.mesh = s < meshes.size() && meshes[s] ? meshes[s]
                                                      : std::make_shared<const TriangleMesh>(marchingCubesField(
                                                            *field, *bounds, surface.desc.iso, scene.mesh));
        traced[s].mesh = surface.mesh;
      }
    }
    tracer = makeTracer(traced);
  });
  const auto* embree = scene.accel == Accel::Embree ? static_cast<const EmbreeTracer*>(tracer.get()) : nullptr;
  cellBvhQuality = embree ? embree->bvhQuality() : BvhQuality::Medium;  // dda/march: no cell BVH
  clippedCellBoxes = embree ? embree->clippedBoxes() : true;
  packetLanes = embree ? embree->packetLanes() : 0;
  double selectionSeconds = 0;
  macrocellsComputed = macrocellsReused = 0;
  for (std::size_t s = 0; s < surfaces.size(); ++s) {
    const SurfaceBuild& built = tracer->surfaceBuilds()[s];
    if (!surfaces[s].mesh) activeCells += built.primitives;
    selectionSeconds += built.selection.seconds;
    macrocellsComputed += built.selection.computedMacrocells;
    macrocellsReused += built.selection.reusedMacrocells;
  }
  warnAboutEmptySurfaces();
  // The selection's time is mostly the per-cell bounds it computed: reported with the bounds.
  boundsSeconds = pendingMacrocellSeconds + selectionSeconds;
  loadSeconds = pendingLoadSeconds;
  prefilterSeconds = pendingPrefilterSeconds;
  pendingLoadSeconds = pendingPrefilterSeconds = pendingMacrocellSeconds = 0;
  buildSeconds = std::max(0.0, watch.seconds() - selectionSeconds);
}

void Renderer::Impl::warnAboutEmptySurfaces() const {
  // The samples' range, for the warnings only (a pass over every sample: not on every build);
  // once the samples are released, the coefficients' (which contains the field's values).
  auto sampleRange = [&] {
    std::ostringstream text;
    if (volume->hasSamples()) {
      const auto [lo, hi] = volume->valueRange();
      text << "samples " << lo << " .. " << hi;
    } else {
      const ValueRange extent = bounds->coefficientExtent();
      text << "coefficients " << extent.lo << " .. " << extent.hi;
    }
    return text.str();
  };
  for (std::size_t s = 0; s < surfaces.size(); ++s) {
    const SurfaceBuild& built = tracer->surfaceBuilds()[s];
    std::ostringstream iso;
    iso << surfaces[s].desc.iso;  // the stream's 6 significant digits, as the messages always had
    if (surfaces[s].mesh) {
      if (surfaces[s].mesh->triangles.empty())
        warn(fmt::format("surface {}: the mesh for isovalue {} is empty ({}); it renders as background", s, iso.str(),
                         sampleRange()));
    } else if (built.candidateCells == 0) {
      warn(fmt::format("surface {}: isovalue {} lies outside the field's range ({}); it renders as background", s,
                       iso.str(), sampleRange()));
    } else if (built.primitives == 0) {
      // Rare: the Bezier ranges hold iso but the clip proves no patch reaches it.
      warn(fmt::format("surface {}: no cell crosses isovalue {}; it renders as background", s, iso.str()));
    }
  }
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

bool Renderer::Impl::primarySegment(const Ray& ray, const BrickFrame* brick, double& t0, double& t1) const {
  t0 = 0, t1 = kInf;
  if (!clipSegment(ray, t0, t1)) return false;
  if (!brick) return true;
  // The owned box in index space: the affine map keeps t (the direction is not renormalised).
  const Affine& indexFromWorld = field->indexFromWorld();
  return clipToBox(indexFromWorld.point(ray.origin), indexFromWorld.vector(ray.direction), brick->ownedIndexBox[0],
                   brick->ownedIndexBox[1], t0, t1);
}

void Renderer::Impl::composite(const Ray& ray, double t0, double t1, TraceHit traced, int x, int y, int sample,
                               ThreadTally& tally, SurfaceHit* firstOpaque, bool shadeHits, const BrickFrame* brick,
                               bool* aovOpaque, Vec3& colorSum, double& coverageSum) const {
  Vec3 color{0, 0, 0};
  double coverage = 0;
  bool haveAov = false;
  for (int layer = 0; layer < kMaxLayers; ++layer) {
    if (layer > 0) traced = intersect(ray, t0, t1, tally);
    if (!traced.valid()) break;
    const SurfaceHit hit = resolve(ray, traced, tally);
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
  if (aovOpaque) *aovOpaque = haveAov;
  // A brick's layer is composited over the others first; the background goes under all of them.
  if (!brick) color += scene.background * (1 - coverage);
  colorSum += color;
  coverageSum += coverage;
}

Renderer::Renderer(const SceneDesc& scene) : Renderer(scene, nullptr) {}

namespace {

void checkFrameSettings(const SceneDesc& scene) {
  if (scene.image.width <= 0 || scene.image.height <= 0) throw Error("image", "width and height must be positive");
  if (scene.image.samplesPerPixel < 1) throw Error("image.samples", "must be at least 1");
  if (scene.threads < 0) throw Error("threads", "must be 0 (all cores) or positive");
}

// What identifies the volume: where the samples come from and how they are read.
bool sameVolumeSource(const VolumeDesc& a, const VolumeDesc& b) {
  return a.path == b.path && a.generator == b.generator && a.load == b.load;
}

// Whether the per-isovalue state built for `a` serves `b` (colours and opacities do not matter).
bool sameTracedSurfaces(const SceneDesc& a, const SceneDesc& b) {
  if (a.accel != b.accel || a.bvhQuality != b.bvhQuality || a.mesh.refine != b.mesh.refine || a.mesh.snap != b.mesh.snap) return false;
  if (a.surfaces.size() != b.surfaces.size()) return false;
  for (std::size_t s = 0; s < a.surfaces.size(); ++s)
    if (a.surfaces[s].iso != b.surfaces[s].iso || a.surfaces[s].geometry != b.surfaces[s].geometry) return false;
  return true;
}

}  // namespace

std::unique_ptr<Renderer> Renderer::overHandedVolume(const SceneDesc& scene, std::shared_ptr<Volume> volume,
                                                     RendererOptions options) {
  CHECK(volume);
  return std::unique_ptr<Renderer>(new Renderer(scene, nullptr, {}, options, std::move(volume)));
}

Renderer::Renderer(const SceneDesc& scene, std::shared_ptr<const Volume> volume, StageCallback onStage,
                   RendererOptions options)
    : Renderer(scene, std::move(volume), std::move(onStage), options, nullptr) {}

Renderer::Renderer(const SceneDesc& scene, std::shared_ptr<const Volume> volume, StageCallback onStage,
                   RendererOptions options, std::shared_ptr<Volume> handedOver)
    : impl_(std::make_unique<Impl>()) {
  Impl& r = *impl_;
  checkFrameSettings(scene);
  r.scene = scene;
  r.onStage = std::move(onStage);
  r.autoBvhQuality = options.autoBvhQuality;  // auto here too is medium (EmbreeTracer)
  // Read and prefilter fused: when the samples would be released anyway and the file can be read
  // by offset (raw, NRRD raw), each z slice is read and converted as the prefilter's x and y passes
  // need it, so the samples are never whole in memory and never a pass of their own. Normals "cd"
  // read the samples later.
  if (!volume && !handedOver && options.releaseSamples && scene.normals != NormalMode::Cd && scene.volume.path) {
    const Stopwatch headerWatch;
    if (std::optional<SlicedSceneVolume> sliced = openSceneVolumeBySlices(scene)) {
      sliced->header->requireCells("rendering");
      r.volume = sliced->header;
      r.pendingLoadSeconds = headerWatch.seconds();
      const SliceSource slices = sliced->slices();
      r.buildField(SampleUse::Keep, &slices);
      sliced->checkFinite();
      setSurfaces(scene.surfaces);
      return;
    }
  }
  if (!volume && !handedOver) r.beginStage(scene.volume.path ? "loading the volume" : "generating the volume");
  const Stopwatch loadWatch;
  std::shared_ptr<Volume> loaded;  // set when this renderer holds the only reference
  if (handedOver) {
    if (handedOver.use_count() == 1) loaded = handedOver;
    r.volume = std::move(handedOver);
  } else if (volume) {
    r.volume = std::move(volume);
  } else {
    loaded = loadSceneVolume(scene);
    r.volume = loaded;
  }
  r.volume->validate();
  r.pendingLoadSeconds = loadWatch.seconds();
  r.volume->requireCells("rendering");
  const bool release = options.releaseSamples && loaded && scene.normals != NormalMode::Cd;
  r.buildField(release ? SampleUse::Consume : SampleUse::Keep);
  if (release) loaded->releaseSamples();
  setSurfaces(scene.surfaces);
}

Renderer::~Renderer() = default;

void Renderer::setScene(const SceneDesc& scene) {
  Impl& r = *impl_;
  checkFrameSettings(scene);
  checkSurfaces(scene.surfaces);
  if (!sameVolumeSource(r.scene.volume, scene.volume))
    throw Error("volume", "cannot change: a Renderer keeps the volume it was made with");
  const bool newField = r.scene.volume.reconstruction != scene.volume.reconstruction ||
                        r.scene.volume.boundary != scene.volume.boundary;
  if (!r.volume->hasSamples()) {
    if (newField)
      throw Error("samples", "a new reconstruction or boundary needs the volume's samples, which this renderer "
                             "released (RendererOptions::releaseSamples)");
    if (scene.normals == NormalMode::Cd)
      throw Error("samples", "normals \"cd\" read the volume's samples, which this renderer released "
                             "(RendererOptions::releaseSamples)");
  }
  const bool newSurfaces = newField || !sameTracedSurfaces(r.scene, scene);
  r.scene = scene;
  if (newField) r.buildField();
  if (newSurfaces) {
    r.build(scene.surfaces, {});
  } else {
    for (std::size_t s = 0; s < r.surfaces.size(); ++s) r.surfaces[s].desc = scene.surfaces[s];
  }
}

void Renderer::setSurfaces(const std::vector<SurfaceDesc>& surfaces) { setSurfaces(surfaces, {}); }

void Renderer::setSurfaces(const std::vector<SurfaceDesc>& surfaces,
                           const std::vector<std::shared_ptr<const TriangleMesh>>& meshes) {
  impl_->scene.surfaces = surfaces;
  impl_->build(surfaces, meshes);
}

const SceneDesc& Renderer::scene() const { return impl_->scene; }
const Volume& Renderer::volume() const { return *impl_->volume; }
const SplineField& Renderer::field() const { return *impl_->field; }
const CellBounds& Renderer::bounds() const { return *impl_->bounds; }

RenderResult Renderer::render(const ProgressCallback& progress) const {
  FrameOptions frame;
  frame.progress = progress;
  return render(frame);
}

RenderResult Renderer::render(const FrameOptions& frame) const {
  const Impl& r = *impl_;
  if ((frame.width == 0) != (frame.height == 0) || frame.width < 0 || frame.height < 0)
    throw Error("image", "width and height must be positive");
  if (frame.samplesPerPixel < 0) throw Error("image.samples", "must be at least 1");
  const int width = frame.width > 0 ? frame.width : r.scene.image.width;
  const int height = frame.height > 0 ? frame.height : r.scene.image.height;
  const int spp = frame.samplesPerPixel > 0 ? frame.samplesPerPixel : r.scene.image.samplesPerPixel;
  if (frame.onlySample && (*frame.onlySample < 0 || *frame.onlySample >= spp))
    throw Error("image.samples", fmt::format("sample {} of {} does not exist", *frame.onlySample, spp));
  const int firstSample = frame.onlySample ? *frame.onlySample : 0;
  const int endSample = frame.onlySample ? firstSample + 1 : spp;
  const bool aovPass = firstSample == 0;  // the pixel-centre AOV ray runs with sample 0
  const ProgressCallback& progress = frame.progress;
  const BrickFrame* brick = frame.brick ? &*frame.brick : nullptr;
  const Camera camera(r.scene.camera, width, height, brick ? brick->cameraWorldBox : r.volume->worldBounds());

  RenderResult result;
  RenderImage& image = result.image;
  const bool aovs = brick ? brick->aovs : frame.aovs;
  image = RenderImage::blank(width, height, aovs);  // colour only: the AOV arrays are never allocated
  if (brick && aovs) image.aovOpaque.assign(std::size_t(width) * height, 0);

  const int tilesX = (width + kTileSize - 1) / kTileSize, tilesY = (height + kTileSize - 1) / kTileSize;
  const int tiles = tilesX * tilesY;
  tbb::enumerable_thread_specific<ThreadTally> tallies;
  std::atomic<int> tilesDone{0};
  std::mutex progressMutex;

  const Stopwatch renderWatch;
  tbb::task_arena arena(r.arenaThreads());
  arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<int>(0, tiles, 1), [&](const tbb::blocked_range<int>& range) {
      ScopedFlushDenormals ftz;
      ThreadTally& tally = tallies.local();
      // Analytic normals take the gradient the callbacks computed at each accepted root.
      tally.scratch.hitGradients = r.scene.normals == NormalMode::Analytic;
      for (int tile = range.begin(); tile < range.end(); ++tile) {
        if (frame.cancel && frame.cancel->load(std::memory_order_relaxed)) return;
        int x0 = (tile % tilesX) * kTileSize, y0 = (tile / tilesX) * kTileSize;
        int x1 = std::min(width, x0 + kTileSize), y1 = std::min(height, y0 + kTileSize);
        if (brick && brick->window) {  // only the pixels that can see the brick
          x0 = std::max(x0, brick->window->x0), x1 = std::min(x1, brick->window->x1);
          y0 = std::max(y0, brick->window->y0), y1 = std::min(y1, brick->window->y1);
        }
        // 4x4 pixel blocks: one packet of primary rays per block and sample.
        for (int by = y0; by < y1; by += kBlockHeight)
          for (int bx = x0; bx < x1; bx += kBlockWidth) {
            std::array<PixelAccumulator, kPacketWidth> pixels;
            std::array<bool, kPacketWidth> inImage{};
            for (int i = 0; i < kPacketWidth; ++i) {
              pixels[i].x = bx + i % kBlockWidth, pixels[i].y = by + i / kBlockWidth;
              inImage[i] = pixels[i].x < x1 && pixels[i].y < y1;
            }
            // One packet of the block's primary rays at pixel offsets (px, py) = at(i); their
            // first hits traced together (or one by one without FrameOptions::packets), then each
            // lane composited on its own.
            auto tracePrimaries = [&](auto at, auto onLane) {
              RayPacket packet;
              for (int i = 0; i < kPacketWidth; ++i) {
                if (!inImage[i]) continue;
                const auto [px, py] = at(i);
                camera.generate(px, py, packet.rays[i]);
                packet.active[i] = r.primarySegment(packet.rays[i], brick, packet.tnear[i], packet.tfar[i]);
              }
              PacketHits hits;
              if (frame.packets) {
                r.tracer->intersectPacket(packet, hits, tally.scratch);
                tally.rays += uint64_t(std::count(packet.active.begin(), packet.active.end(), true));
              } else {
                for (int i = 0; i < kPacketWidth; ++i)
                  if (packet.active[i]) hits[i] = r.intersect(packet.rays[i], packet.tnear[i], packet.tfar[i], tally);
              }
              for (int i = 0; i < kPacketWidth; ++i)
                if (inImage[i]) onLane(i, packet.rays[i], packet.tnear[i], packet.tfar[i], hits[i]);
            };
            for (int s = firstSample; s < endSample; ++s)
              tracePrimaries([&](int i) { return pixelSample(pixels[i].x, pixels[i].y, s, spp); },
                             [&](int i, const Ray& ray, double t0, double t1, const TraceHit& first) {
                               PixelAccumulator& pixel = pixels[i];
                               r.composite(ray, t0, t1, first, pixel.x, pixel.y, s, tally,
                                           spp == 1 ? &pixel.aov : nullptr, true, brick,
                                           spp == 1 ? &pixel.aovOpaque : nullptr, pixel.sum, pixel.coverage);
                             });
            // AOVs come from the unjittered pixel-centre ray whatever the sample count: at spp > 1
            // one more packet, walked without shading.
            if (spp > 1 && aovs && aovPass)
              tracePrimaries([&](int i) { return std::pair{pixels[i].x + 0.5, pixels[i].y + 0.5}; },
                             [&](int i, const Ray& ray, double t0, double t1, const TraceHit& first) {
                               PixelAccumulator& pixel = pixels[i];
                               Vec3 unusedColor;  // the walk only finds the AOV hit
                               double unusedCoverage = 0;
                               r.composite(ray, t0, t1, first, pixel.x, pixel.y, 0, tally, &pixel.aov, false, brick,
                                           &pixel.aovOpaque, unusedColor, unusedCoverage);
                             });
            for (int i = 0; i < kPacketWidth; ++i) {
              if (!inImage[i]) continue;
              PixelAccumulator& pixel = pixels[i];
              const int x = pixel.x, y = pixel.y;
              const int samples = endSample - firstSample;
              const std::size_t p = std::size_t(y) * width + x;
              if (brick && aovs) image.aovOpaque[p] = pixel.aovOpaque;
              for (int k = 0; k < 3; ++k) image.rgba[4 * p + k] = float(pixel.sum[k] / samples);
              image.rgba[4 * p + 3] = float(pixel.coverage / samples);
              const SurfaceHit& aov = pixel.aov;
              if (aovs && aov.surface >= 0) {
                image.depth[p] = float(aov.t);
                for (int k = 0; k < 3; ++k) {
                  image.normal[3 * p + k] = float(aov.normal[k]);
                  image.position[3 * p + k] = float(aov.position[k]);
                  image.cell[3 * p + k] = aov.cell[k] + (brick ? int32_t(brick->cellOffset[k]) : 0);
                }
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
  if (frame.cancel && frame.cancel->load()) throw RenderCancelled();
  RenderStats& stats = result.stats;
  stats.renderSeconds = renderWatch.seconds();
  for (const ThreadTally& t : tallies) {
    stats.rays += t.rays;
    stats.callbacks += t.scratch.counters.callbacks;
    stats.roots += t.scratch.counters.roots;
    stats.rootIterations += t.scratch.counters.rootIterations;
    stats.floatRejects += t.scratch.counters.floatRejects;
    stats.floatRoots += t.scratch.counters.floatRoots;
    stats.shellRejects += t.scratch.counters.shellRejects;
  }
  stats.raysPerSecond = stats.renderSeconds > 0 ? double(stats.rays) / stats.renderSeconds : 0.0;
  stats.loadSeconds = r.loadSeconds;
  stats.prefilterSeconds = r.prefilterSeconds;
  stats.boundsSeconds = r.boundsSeconds;
  stats.buildSeconds = r.buildSeconds;
  stats.macrocellsComputed = r.macrocellsComputed;
  stats.macrocellsReused = r.macrocellsReused;
  stats.activeCells = r.activeCells;
  stats.bvhBytes = r.tracer->accelerationBytes();
  stats.bvhQuality = r.cellBvhQuality;
  stats.clippedCellBoxes = r.clippedCellBoxes;
  stats.packetLanes = frame.packets ? r.packetLanes : 0;
  stats.peakRssBytes = peakRssBytes();
  return result;
}

}  // namespace isospline
