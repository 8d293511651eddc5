// The library API every front end holds (the command line, the viewer, Python, MPI ranks). A
// Renderer owns the isovalue-independent state (volume, spline coefficients, per-cell bounds) and
// rebuilds only the per-isovalue state (active cells, BVH) when the surfaces change, so an
// isovalue sweep or a slider reuses the field. Frames of any size render into a RenderImage, with
// a cancel flag and a progress callback.
//
// Threads: render() is const and may run concurrently with other render() calls on the same
// Renderer; setScene() and setSurfaces() need exclusive access (no render in flight).
#pragma once

#include <atomic>
#include <cstdint>
#include <exception>
#include <functional>
#include <memory>
#include <optional>
#include <utility>
#include <array>
#include <string>
#include <vector>

#include "isospline/render/film.h"
#include "isospline/field/spline_field.h"
#include "isospline/scene/scene_desc.h"
#include "isospline/volume/volume.h"

namespace isospline {

class CellBounds;
class SplineField;
struct TriangleMesh;

struct RenderStats {
  uint64_t rays = 0;             // primary + secondary rays traced
  uint64_t callbacks = 0;        // per-cell visits: callbacks per ray lane (dda: cells root-found)
  uint64_t roots = 0;            // roots accepted
  uint64_t rootIterations = 0;   // subdivision + Newton-bisection steps
  uint64_t floatRejects = 0;     // callbacks the float first pass settled without the double pass
  uint64_t floatRoots = 0;       // roots the float pass isolated and point values certified (no double pass)
  uint64_t shellRejects = 0;     // callbacks whose ray segment missed the cell's shell (iso_cell_shell.h)
  double raysPerSecond = 0;
  // What building the current state cost (the same for every frame until a rebuild):
  double loadSeconds = 0;        // reading or generating the volume (0 for a volume given in memory)
  double prefilterSeconds = 0;   // the spline coefficients (interpolation prefilter, padding)
  double boundsSeconds = 0;      // macrocell ranges + the per-cell bounds this build computed
  double buildSeconds = 0;       // the rest of the per-isovalue build: selection, clip, meshes, BVH
  uint64_t macrocellsComputed = 0;  // macrocells whose per-cell bounds this build computed
  uint64_t macrocellsReused = 0;    // candidate macrocells an earlier build had computed
  double renderSeconds = 0;
  uint64_t activeCells = 0;
  uint64_t bvhBytes = 0;
  BvhQuality bvhQuality = BvhQuality::Medium;  // the cell BVH's build quality ("auto" resolved)
  bool clippedCellBoxes = true;  // false: whole candidate cells as primitive boxes (EmbreeTracer)
  int packetLanes = 0;  // lanes per Embree packet call (EmbreeTracer::packetLanes); 0: dda/march, or no packets
  uint64_t peakRssBytes = 0;

  // Adds another render's ray and root counters (rays .. shellRejects): what every total over
  // frames or ranks sums; the times and sizes each total combines in its own way.
  void addTraceCounts(const RenderStats& o) {
    rays += o.rays;
    callbacks += o.callbacks;
    roots += o.roots;
    rootIterations += o.rootIterations;
    floatRejects += o.floatRejects;
    floatRoots += o.floatRoots;
    shellRejects += o.shellRejects;
  }
};

struct RenderResult {
  RenderImage image;
  RenderStats stats;
};

// Called from worker threads as tiles finish (one call at a time): (tiles done, tiles total).
using ProgressCallback = std::function<void(int done, int total)>;

// Called as each long setup stage begins ("loading the volume", "prefiltering", "bounding
// macrocells", "building surfaces"), on the thread that called the Renderer.
using StageCallback = std::function<void(const std::string& stage)>;

// What render() throws when FrameOptions::cancel was set before the frame finished.
class RenderCancelled : public std::exception {
 public:
  const char* what() const noexcept override { return "render cancelled"; }
};

// A frame of one brick of a volume split across processes (docs/mpi.md): the Renderer holds the
// brick's samples plus ghosts, and its image is one layer of the whole frame, composited with the
// other bricks' front to back (render/composite.h).
struct BrickFrame {
  // The cells this brick owns, in the index space of the Renderer's volume: every primary ray is
  // limited to its part inside this box, so each surface point is drawn by one brick.
  std::array<Vec3, 2> ownedIndexBox;
  // What an auto camera frames: the whole volume's world bounds (not the brick's), so every brick
  // renders through the same camera.
  std::pair<Vec3, Vec3> cameraWorldBox;
  // Where the Renderer's volume starts in the whole volume (samples): added to the cell AOV, so
  // cells are named as single-node names them.
  std::array<int64_t, 3> cellOffset{0, 0, 0};
  // False: colour only, no AOV arrays (an output without AOV channels): 40 of the 57 bytes per
  // pixel a layer holds and sends.
  bool aovs = true;
  // Set: only these pixels can see the owned box (brickPixelWindow, render/composite.h); the
  // rest of the layer is left empty without tracing a ray. Unset: the whole frame.
  std::optional<PixelWindow> window;
};

// Per-frame settings that change nothing the renderer has built.
struct FrameOptions {
  int width = 0, height = 0;  // 0: the scene's image size (both or neither)
  int samplesPerPixel = 0;    // 0: the scene's
  // Set: only sample `onlySample` of each pixel's samplesPerPixel (the same jitter and random
  // numbers as in the full frame), so a caller can composite the samples apart and average them
  // after: what distributed frames do, whose bricks must composite each sample, not the pixel's
  // mean. The AOVs (from the pixel-centre ray) are computed with sample 0 only.
  std::optional<int> onlySample;
  // Polled before each 16x16 tile: once set, the remaining tiles are skipped and render() throws
  // RenderCancelled (a viewer cancels the frame in flight when a new request comes).
  const std::atomic<bool>* cancel = nullptr;
  ProgressCallback progress;
  // Set: render one brick's layer: premultiplied RGBA over nothing (no background; the
  // compositor adds it once, compositeBackground), RenderImage::aovOpaque filled.
  std::optional<BrickFrame> brick;
  // Primary rays in 16-ray packets (4x4 pixel blocks, Tracer::intersectPacket); false: one ray at a
  // time. The image is the same bit for bit (tested): a switch for tests and benchmarks.
  bool packets = true;
  // False: colour only, the AOV arrays (depth, normal, position, cell) are neither allocated nor
  // filled: for an 8-bit output, which stores RGB only (outputNeedsAovs, render/film.h). Zeroing
  // them was 0.02 s of a 1024^2 frame, in one thread. A brick frame follows BrickFrame::aovs.
  bool aovs = true;
};

// How a Renderer may treat what it was given.
struct RendererOptions {
  // Free the volume's samples once the field's coefficients exist (every reconstruction keeps its
  // own padded copy): 4 bytes per voxel less from the cell bounds on, where the peak of a large
  // CT's render is. Takes effect only when the renderer holds the only reference to the volume
  // (it loaded the volume itself, or was handed a mutable one's only reference) and the scene's normals are not "cd" (central
  // differences read the samples). Afterwards setScene refuses, as Error("samples", ...), what
  // needs the samples again: normals "cd", another reconstruction or boundary. The field's
  // range then comes from its coefficients. For front ends that render one volume at a few
  // isovalues and cameras (the command line).
  bool releaseSamples = false;
  // The cell BVH's build quality where the scene says "auto" (trace/bvh_quality.h): medium, the
  // faster traversal, for front ends that render many frames per build (viewer, Python); the
  // command line sets Auto, which decides per build by candidate cells per primary ray
  // (resolveBvhQuality, trace/embree_tracer.h; docs/renderer.md, "BVH quality").
  BvhQuality autoBvhQuality = BvhQuality::Medium;
};

class Renderer {
 public:
  // Loads or generates the volume and builds the field and per-cell bounds.
  explicit Renderer(const SceneDesc& scene);
  // Renders `volume` (when set) in place of scene.volume's path/generator (tests, front ends that
  // hold the samples in memory, MPI bricks). `onStage` hears of each setup stage, now and in later
  // rebuilds (setScene, setSurfaces).
  Renderer(const SceneDesc& scene, std::shared_ptr<const Volume> volume, StageCallback onStage = {},
           RendererOptions options = {});
  // A renderer over a volume the caller hands over (an MPI rank's brick): when `volume` is the
  // only reference to it (moved in), options.releaseSamples frees its samples as it does for a
  // volume the renderer loaded.
  static std::unique_ptr<Renderer> overHandedVolume(const SceneDesc& scene, std::shared_ptr<Volume> volume,
                                                    RendererOptions options);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  // Replaces the scene, rebuilding only what the change needs: the field and cell bounds when the
  // reconstruction or boundary changed; the active cells and BVH when an isovalue, a surface's
  // geometry, the surface count, the mesh settings or the accel changed; nothing for the camera,
  // lights, colours, opacities, clip, shading, image or output. The volume itself cannot change:
  // a different volume.path, generator or load options is an Error("volume", ...).
  void setScene(const SceneDesc& scene);
  // Replaces the surfaces (isovalues, colours, ...) and rebuilds the per-isovalue state.
  void setSurfaces(const std::vector<SurfaceDesc>& surfaces);
  // The same, drawing meshes[s] (where given and set) for mesh surface s instead of extracting
  // one with scene().mesh: for a caller that has meshed field() already (compare). The mesh is
  // shared, not copied; scene().mesh.smoothNormals still applies.
  void setSurfaces(const std::vector<SurfaceDesc>& surfaces,
                   const std::vector<std::shared_ptr<const TriangleMesh>>& meshes);

  RenderResult render(const FrameOptions& frame = {}) const;
  RenderResult render(const ProgressCallback& progress) const;

  const SceneDesc& scene() const;
  // The isovalue-independent state, for tools that mesh or measure what is rendered.
  const Volume& volume() const;
  const SplineField& field() const;
  const CellBounds& bounds() const;

 private:
  // Both public forms: `handedOver` set for a mutable volume the caller handed over.
  Renderer(const SceneDesc& scene, std::shared_ptr<const Volume> volume, StageCallback onStage,
           RendererOptions options, std::shared_ptr<Volume> handedOver);
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace isospline
