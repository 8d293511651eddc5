// The reference paths behind the same Renderer: `embree` and `dda` must give the same hits
// (identical hit masks, depths within the root tolerance), `march` (Open VKL-style half-voxel
// steps) misses a crossing pair closer than its step that `embree` finds.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "isospline/render/renderer.h"
#include "isospline/volume/generators.h"
#include "support/render_test_util.h"

namespace isospline::test {

namespace {

struct Comparison {
  int hitsA = 0, hitsB = 0, maskMismatches = 0;
  double maxDepthDifference = 0;
};

Comparison compareHits(const RenderImage& a, const RenderImage& b) {
  Comparison c;
  for (std::size_t p = 0; p < a.depth.size(); ++p) {
    const bool ha = std::isfinite(a.depth[p]), hb = std::isfinite(b.depth[p]);
    c.hitsA += ha;
    c.hitsB += hb;
    if (ha != hb) ++c.maskMismatches;
    else if (ha) c.maxDepthDifference = std::max(c.maxDepthDifference, double(std::abs(a.depth[p] - b.depth[p])));
  }
  return c;
}

RenderImage renderWith(SceneDesc scene, Accel accel, std::shared_ptr<const Volume> volume = nullptr) {
  scene.accel = accel;
  return Renderer(scene, std::move(volume)).render().image;
}

}  // namespace

TEST_CASE("embree and dda give the same hits on Marschner-Lobb 64^3", "[render][accel]") {
  SceneDesc scene;
  GeneratorOptions g;
  g.kind = "marschner-lobb";
  g.size = 64;
  scene.volume.generator = g;
  scene.surfaces = {SurfaceDesc{}};
  scene.surfaces[0].iso = 0.5;
  scene.camera.type = CameraType::Auto;
  scene.camera.elevation = 35;
  scene.camera.zoom = 1.5;
  scene.image.width = scene.image.height = 64;
  scene.threads = 2;
  const RenderImage embree = renderWith(scene, Accel::Embree), dda = renderWith(scene, Accel::Dda);
  const Comparison c = compareHits(embree, dda);
  CAPTURE(c.hitsA, c.maxDepthDifference);
  CHECK(c.hitsA > 1500);
  CHECK(c.maskMismatches == 0);
  // Both run the same per-cell clip and root finder on the same double index-space ray (the
  // callback takes it from the trace context, not Embree's float copy): the same t, bit for bit.
  CHECK(c.maxDepthDifference == 0);
}

TEST_CASE("embree and dda give the same hits on a real CT (VTK headsq, skin 500)", "[render][accel]") {
  const std::string path = std::string(ISOSPLINE_SHARED_DATA) + "/vtk-headsq-quarter/quarter.nhdr";
  if (!std::filesystem::exists(path)) {
    WARN("no shared data at " << path << ": skipping");
    return;
  }
  SceneDesc scene;
  scene.volume.path = path;
  scene.surfaces = {SurfaceDesc{}};
  scene.surfaces[0].iso = 500;
  scene.camera.type = CameraType::Auto;
  scene.camera.azimuth = 20;
  scene.image.width = scene.image.height = 48;
  scene.threads = 2;
  const RenderImage embree = renderWith(scene, Accel::Embree), dda = renderWith(scene, Accel::Dda);
  const Comparison c = compareHits(embree, dda);
  CAPTURE(c.hitsA, c.maxDepthDifference);
  CHECK(c.hitsA > 300);
  CHECK(c.maskMismatches == 0);
  CHECK(c.maxDepthDifference == 0);
}

TEST_CASE("embree and dda agree bit for bit on flipped and on rotated anisotropic grids", "[render][accel]") {
  // A sphere sampled on an anisotropic grid whose x and z index axes point against the world's
  // (no rotation: the tracer boxes the cells in world space, without the instance), and on the
  // same grid rotated about z (the cells in index space, through the instance). Both must give
  // the DDA's hits exactly, and hits on the sphere.
  const Vec3 c{10, -5, 3};
  const double R = 0.5, a = 0.5;
  for (const Mat3& direction : {Mat3::fromColumns({-1, 0, 0}, {0, 1, 0}, {0, 0, -1}),
                                Mat3::fromColumns({std::cos(a), std::sin(a), 0}, {-std::sin(a), std::cos(a), 0}, {0, 0, -1})}) {
    const auto volume = sphereOnGrid(c, R, direction);
    const SceneDesc scene = sphereOnGridScene(c, 48);
    const RenderImage embree = renderWith(scene, Accel::Embree, volume), dda = renderWith(scene, Accel::Dda, volume);
    const Comparison cmp = compareHits(embree, dda);
    CAPTURE(direction.m[0][1], cmp.hitsA, cmp.maxDepthDifference);
    CHECK(cmp.hitsA > 300);
    CHECK(cmp.maskMismatches == 0);
    CHECK(cmp.maxDepthDifference == 0);
    for (std::size_t p = 0; p < embree.depth.size(); ++p) {
      if (!std::isfinite(embree.depth[p])) continue;
      const Vec3 hit{embree.position[3 * p], embree.position[3 * p + 1], embree.position[3 * p + 2]};
      REQUIRE(std::abs(length(hit - c) - R) < 1e-3);
    }
  }
}

TEST_CASE("Two crossings a tenth of a voxel apart: embree and dda find them, march misses", "[render][accel]") {
  // f = 1 - 0.01 (x - 10.3)^2 along x only: the interpolation spline reproduces the quadratic (up
  // to a boundary effect decaying as 0.27^distance), so f = iso = 1 - 0.01 * 0.05^2 at x = 10.25
  // and 10.35: both in cell 10, 0.1 voxel apart. March samples from the grid entry x = 0 in half
  // voxels, at 10.0 and 10.5, both below iso: it sees no sign change.
  auto volume = std::make_shared<Volume>();
  volume->allocate({22, 4, 4});
  volume->source = "close pair";
  for (int64_t k = 0; k < 4; ++k)
    for (int64_t j = 0; j < 4; ++j)
      for (int64_t i = 0; i < 22; ++i) volume->at(i, j, k) = float(1.0 - 0.01 * (i - 10.3) * (i - 10.3));
  SceneDesc scene;
  scene.surfaces = {SurfaceDesc{}};
  scene.surfaces[0].iso = 1.0 - 0.01 * 0.05 * 0.05;
  scene.camera.type = CameraType::Orthographic;
  scene.camera.eye = {-5, 1.5, 1.5};
  scene.camera.lookAt = {0, 1.5, 1.5};
  scene.camera.up = {0, 0, 1};
  scene.camera.height = 2;
  scene.image.width = scene.image.height = 4;
  scene.threads = 1;
  for (Accel accel : {Accel::Embree, Accel::Dda}) {
    const RenderImage im = renderWith(scene, accel, volume);
    for (float depth : im.depth) CHECK(depth == Approx(15.25).margin(2e-3));  // x = 10.25, eye at -5
  }
  const RenderImage march = renderWith(scene, Accel::March, volume);
  for (float depth : march.depth) CHECK(std::isinf(depth));
}

TEST_CASE("Clipped cell boxes: at most 1.5 callbacks per ray on a sphere filling the view", "[render][accel]") {
  // The count target, on the benchmark's sphere framing at a smaller image (the count per
  // ray does not depend on the resolution, only on which cells the rays cross). Whole unit cells
  // as primitive boxes gave ~2 here; the per-cell isoCellBox clip brings it near 1.
  SceneDesc scene;
  GeneratorOptions g;
  g.kind = "sphere";
  g.size = 128;
  scene.volume.generator = g;
  scene.surfaces = {SurfaceDesc{}};
  scene.surfaces[0].iso = 0.0;
  scene.camera.type = CameraType::Auto;
  scene.camera.azimuth = 30;
  scene.camera.elevation = 25;
  scene.camera.zoom = 2.5;
  scene.image.width = scene.image.height = 128;
  scene.threads = 2;
  const RenderResult result = Renderer(scene).render();
  const RenderStats& s = result.stats;
  int hits = 0;
  for (float depth : result.image.depth) hits += std::isfinite(depth);
  const double callbacksPerRay = double(s.callbacks) / double(s.rays);
  CAPTURE(s.rays, s.callbacks, hits, callbacksPerRay);
  CHECK(hits > 0.5 * 128 * 128);  // the sphere fills most of the view
  CHECK(callbacksPerRay <= 1.5);
  CHECK(s.callbacks >= uint64_t(hits));  // every hit came from a callback
}

}  // namespace isospline::test
