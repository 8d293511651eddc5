#include "isospline/render/compare/mesh_comparison.h"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>

#include "isospline/core/atomic_file.h"
#include "isospline/core/error.h"
#include "isospline/core/timer.h"
#include "isospline/field/cell_bounds.h"
#include "isospline/field/spline_field.h"
#include "isospline/mesh/cgal/distance_check.h"
#include "isospline/mesh/implicit_distance.h"
#include "isospline/mesh/marching_cubes.h"
#include "isospline/render/renderer.h"
#include "isospline/scene/scene_volume.h"

namespace isospline {
namespace {

using mesh::DistanceStats;
using nlohmann::json;

json statsJson(const DistanceStats& s) { return {{"mean", s.mean}, {"rms", s.rms}, {"p95", s.p95}, {"max", s.max}, {"count", s.count}}; }

DistanceStats scaled(DistanceStats s, double factor) {
  s.mean *= factor;
  s.rms *= factor;
  s.p95 *= factor;
  s.max *= factor;
  return s;
}

// Black -> red -> yellow -> white over [0, 1].
std::array<float, 3> heat(double t) {
  t = std::clamp(t, 0.0, 1.0);
  return {float(std::min(1.0, 3 * t)), float(std::clamp(3 * t - 1, 0.0, 1.0)), float(std::clamp(3 * t - 2, 0.0, 1.0))};
}

// A heat map of per-pixel values (NaN: no comparison possible; shown dark blue), scaled to `top`.
void writeHeatMap(const std::string& path, int width, int height, const std::vector<double>& values, double top) {
  RenderImage image;
  image.width = width;
  image.height = height;
  image.rgba.assign(std::size_t(4) * std::size_t(width) * std::size_t(height), 1.0f);
  for (std::size_t p = 0; p < values.size(); ++p) {
    std::array<float, 3> c{0.02f, 0.02f, 0.12f};
    if (std::isfinite(values[p])) c = heat(top > 0 ? values[p] / top : 0);
    for (int k = 0; k < 3; ++k) image.rgba[4 * p + std::size_t(k)] = c[std::size_t(k)];
  }
  OutputDesc output;
  output.path = path;
  writeRenderImage(image, output);
}

}  // namespace

json compareMeshes(const SceneDesc& sceneIn, std::shared_ptr<const Volume> volumeIn, const MeshComparisonOptions& options) {
  const std::string name = options.name.empty() ? std::string("scene") : options.name;
  const std::vector<int>& refinements = options.refinements;
  if (refinements.empty()) throw Error("refine", "must list at least one refinement");
  for (int r : refinements)
    if (r < 1 || r > kMaxMeshRefine) throw Error("refine", fmt::format("refinements are integers 1..{}", kMaxMeshRefine));
  const SceneDesc& scene = sceneIn;
  if (scene.surfaces.empty()) throw Error(name, "the scene has no surface to compare");
  SurfaceDesc surface = scene.surfaces.front();
  surface.opacity = 1.0;
  const double iso = surface.iso;
  if (!options.imagesFolder.empty()) createOutputFolder(options.imagesFolder, "--images");

  const std::shared_ptr<const Volume> volume = volumeIn ? std::move(volumeIn) : loadSceneVolume(scene);
  // One voxel in world units, for image-space and mesh distances: the mean spacing.
  const double voxel = (volume->spacing.x + volume->spacing.y + volume->spacing.z) / 3.0;

  // The implicit surface, rendered once: its hit points and the reference depth/normal images.
  // The same renderer draws each mesh later; its field and bounds serve the extraction too.
  SceneDesc implicitScene = scene;
  implicitScene.surfaces = {surface};
  implicitScene.surfaces[0].geometry = SurfaceGeometry::Implicit;
  implicitScene.shadows = false;
  implicitScene.ambientOcclusion.samples = 0;
  implicitScene.image.samplesPerPixel = 1;
  Renderer renderer(implicitScene, volume);
  const SplineField& field = renderer.field();
  const CellBounds& bounds = renderer.bounds();
  RenderResult implicitRender = renderer.render();
  const RenderImage& ref = implicitRender.image;
  const std::size_t pixels = std::size_t(ref.width) * std::size_t(ref.height);
  std::vector<Vec3> hits;
  for (std::size_t p = 0; p < pixels; ++p)
    if (std::isfinite(ref.depth[p]))
      hits.push_back({ref.position[3 * p], ref.position[3 * p + 1], ref.position[3 * p + 2]});
  if (hits.empty()) warn(name + ": the implicit surface is not in view; implicit-to-mesh distances are empty");

  // CGAL's Hausdorff distance needs a second mesh: the snapped mesh at the finest refinement.
  const int finest = *std::max_element(refinements.begin(), refinements.end());
  MeshDesc referenceDesc = scene.mesh;
  referenceDesc.refine = finest;
  referenceDesc.snap = true;
  const TriangleMesh reference = marchingCubesField(field, bounds, iso, referenceDesc);

  json report = json::array();
  for (int refine : refinements) {
    MeshDesc desc = scene.mesh;
    desc.refine = refine;
    const Stopwatch watch;
    const auto meshPtr = std::make_shared<const TriangleMesh>(marchingCubesField(field, bounds, iso, desc));
    const TriangleMesh& meshR = *meshPtr;
    const double seconds = watch.seconds();
    if (meshR.triangles.empty()) throw Error(name, fmt::format("the mesh at refine {} is empty", refine));

    std::vector<Vec3> vertices;
    vertices.reserve(meshR.vertices.size());
    for (const auto& v : meshR.vertices) vertices.push_back({v[0], v[1], v[2]});
    std::vector<double> m2iWorld, m2iVoxels;
    for (const auto& d : mesh::distancesToImplicit(field, iso, vertices)) {
      m2iWorld.push_back(d.world);
      m2iVoxels.push_back(d.voxels);
    }
    const mesh::PointToMeshDistance toMesh(meshR);
    const DistanceStats i2m = mesh::summarize(toMesh.distances(hits));
    const double hausdorff = mesh::approximateHausdorff(meshR, reference, 0.5 * voxel);

    // Image space: this very mesh through the same renderer and camera.
    SurfaceDesc meshSurface = implicitScene.surfaces[0];
    meshSurface.geometry = SurfaceGeometry::Mesh;
    renderer.setSurfaces({meshSurface}, {meshPtr});
    const RenderImage img = renderer.render().image;
    std::vector<double> depthDiff(pixels, NAN), normalDeg(pixels, NAN), mismatch(pixels, NAN);
    std::size_t covered = 0, mismatched = 0;
    for (std::size_t p = 0; p < pixels; ++p) {
      const bool a = std::isfinite(ref.depth[p]), b = std::isfinite(img.depth[p]);
      if (a || b) {
        ++covered;
        mismatch[p] = a != b ? 1.0 : 0.0;
        if (a != b) ++mismatched;
      }
      if (a && b) {
        depthDiff[p] = std::abs(double(ref.depth[p]) - double(img.depth[p]));
        const Vec3 n0{ref.normal[3 * p], ref.normal[3 * p + 1], ref.normal[3 * p + 2]};
        const Vec3 n1{img.normal[3 * p], img.normal[3 * p + 1], img.normal[3 * p + 2]};
        const double c = std::clamp(dot(normalize(n0), normalize(n1)), -1.0, 1.0);
        normalDeg[p] = std::acos(c) * 180.0 / M_PI;
      }
    }
    const DistanceStats depth = mesh::summarize(depthDiff);
    const DistanceStats normal = mesh::summarize(normalDeg);
    const double mismatchFraction = covered ? double(mismatched) / double(covered) : 0.0;
    if (!options.imagesFolder.empty()) {
      const std::string base = fmt::format("{}/refine{}", options.imagesFolder, refine);
      // Scaled to twice the p95, so a few silhouette pixels do not wash the map out.
      writeHeatMap(base + "_depth.png", ref.width, ref.height, depthDiff, std::max(2 * depth.p95, 1e-12));
      writeHeatMap(base + "_normal.png", ref.width, ref.height, normalDeg, std::max(2 * normal.p95, 1e-12));
      writeHeatMap(base + "_mismatch.png", ref.width, ref.height, mismatch, 1.0);
    }

    const DistanceStats m2iW = mesh::summarize(m2iWorld), m2iV = mesh::summarize(m2iVoxels);
    report.push_back({{"refine", refine},
                      {"triangles", meshR.triangles.size()},
                      {"vertices", meshR.vertices.size()},
                      {"extraction_seconds", seconds},
                      {"mesh_to_implicit", {{"world", statsJson(m2iW)}, {"voxels", statsJson(m2iV)}}},
                      {"implicit_to_mesh", {{"world", statsJson(i2m)}, {"voxels", statsJson(scaled(i2m, 1 / voxel))}}},
                      {"hausdorff", {{"world", hausdorff}, {"voxels", hausdorff / voxel},
                                     {"reference", fmt::format("snapped mesh at refine {}", finest)}}},
                      {"image_depth", {{"world", statsJson(depth)}, {"voxels", statsJson(scaled(depth, 1 / voxel))}}},
                      {"image_normal_deg", statsJson(normal)},
                      {"image_mismatch_fraction", mismatchFraction}});
  }
  return {{"iso", iso}, {"implicit_hits", hits.size()}, {"voxel", voxel}, {"refinements", report}};
}

}  // namespace isospline
