// The renderer's entry points. A Renderer owns the isovalue-independent state (volume,
// spline coefficients, per-cell bounds) and rebuilds only the per-isovalue state (active cells,
// BVH) when the surfaces change, so an isovalue sweep reuses the field.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "isospline/scene/scene_desc.h"
#include "isospline/volume/volume.h"

namespace isospline {

class CellBounds;
struct TriangleMesh;

struct RenderStats {
  uint64_t rays = 0;             // primary + secondary rays traced
  uint64_t callbacks = 0;        // per-cell visits: callbacks per ray lane (dda: cells root-found)
  uint64_t roots = 0;            // roots accepted
  uint64_t rootIterations = 0;   // subdivision + Newton-bisection steps
  double raysPerSecond = 0;
  double buildSeconds = 0;       // active-cell selection + BVH build
  double renderSeconds = 0;
  uint64_t activeCells = 0;
  uint64_t bvhBytes = 0;
  uint64_t peakRssBytes = 0;
};

// Linear RGBA plus the AOVs of the first opaque hit of each pixel-centre ray.
struct RenderImage {
  int width = 0, height = 0;
  std::vector<float> rgba;      // 4 per pixel, linear, A = coverage
  std::vector<float> depth;     // world distance, +inf on a miss
  std::vector<float> normal;    // 3 per pixel, world, unit, facing the camera; 0 on a miss
  std::vector<float> position;  // 3 per pixel, world
  std::vector<int32_t> cell;    // 3 per pixel, -1 on a miss
};

struct RenderResult {
  RenderImage image;
  RenderStats stats;
};

// Called from worker threads as tiles finish: (tiles done, tiles total).
using ProgressCallback = std::function<void(int done, int total)>;

class Renderer {
 public:
  // Loads or generates the volume and builds the field and per-cell bounds.
  explicit Renderer(const SceneDesc& scene);
  // Renders `volume` in place of scene.volume's path/generator (tests, tools that build volumes).
  Renderer(const SceneDesc& scene, std::shared_ptr<const Volume> volume);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  // Replaces the surfaces (isovalues, colours, ...) and rebuilds only the per-isovalue state.
  void setSurfaces(const std::vector<SurfaceDesc>& surfaces);
  // The same, drawing meshes[s] (where given and set) for mesh surface s instead of extracting
  // one with scene().mesh: for a caller that has meshed field() already (compare). The mesh is
  // shared, not copied; scene().mesh.smoothNormals still applies.
  void setSurfaces(const std::vector<SurfaceDesc>& surfaces,
                   const std::vector<std::shared_ptr<const TriangleMesh>>& meshes);
  RenderResult render(const ProgressCallback& progress = {});

  const SceneDesc& scene() const;
  // The isovalue-independent state, for tools that mesh or measure what is rendered.
  const SplineField& field() const;
  const CellBounds& bounds() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Writes PNG/JPEG/TIFF (sRGB 8-bit) or EXR (linear float, with the requested AOV channels named
// `depth normal.x normal.y normal.z position.x position.y position.z cell.i cell.j cell.k`).
void writeRenderImage(const RenderImage& image, const OutputDesc& output);

}  // namespace isospline
