// The renderer end to end on analytic fields: hit depths and normals against exact ray-sphere
// intersections, rays exactly along cell faces/edges/corners, anisotropic + oblique grids,
// isovalues outside the data range, thread-count determinism.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>
#include <iostream>
#include <numbers>
#include <sstream>

#include "isospline/volume/generators.h"
#include "isospline/render/renderer.h"
#include "support/render_test_util.h"

namespace isospline::test {

namespace {

// The interpolation spline reproduces cubics, so its error on the sphere R - r is O(h^4) (h = 1/16:
// well below 1e-4 in value, and |grad| = 1); 3e-4 leaves room for the float samples and still
// fails for the approximation spline, which shifts the surface by h^2 / (3 R) = 2.2e-3.
constexpr double kRadiusTolerance = 3e-4;
constexpr double kNormalTolerance = 5e-3;
// Along a ray, a radial error e becomes a depth error e R / sqrt(R^2 - r^2) (r: the ray's
// distance from the centre): checks of depth keep to r^2 <= R^2 / 2, where the factor is <= sqrt 2.
constexpr double kDepthTolerance = 1.5 * kRadiusTolerance;

// Exact first intersection of o + t d (|d| = 1) with the sphere |p| = R; NaN on a miss.
double raySphere(const Vec3& o, const Vec3& d, double R) {
  const double b = dot(o, d), c = dot(o, o) - R * R, disc = b * b - c;
  return disc < 0 ? std::nan("") : -b - std::sqrt(disc);
}

struct CerrCapture {
  std::ostringstream text;
  std::streambuf* saved;
  CerrCapture() : saved(std::cerr.rdbuf(text.rdbuf())) {}
  ~CerrCapture() { std::cerr.rdbuf(saved); }
};

}  // namespace

TEST_CASE("Orthographic sphere: depth and normal match the exact ray-sphere intersection", "[render]") {
  const double R = 0.6;
  SceneDesc scene = sphereScene(33, 48);
  Renderer renderer(scene);
  const RenderResult result = renderer.render();
  const RenderImage& im = result.image;
  int hits = 0;
  for (int y = 0; y < im.height; ++y)
    for (int x = 0; x < im.width; ++x) {
      // The pinned orthographic model: origin eye + (u' right + v' up) h/2, right = +x, up = +z.
      const Vec3 o{2.0 * (x + 0.5) / im.width - 1.0, -4.0, 1.0 - 2.0 * (y + 0.5) / im.height};
      const double r2 = o.x * o.x + o.z * o.z;
      const std::size_t p = std::size_t(y) * im.width + x;
      if (r2 > 0.95 * R * R) {
        if (r2 > 1.05 * R * R) CHECK(std::isinf(im.depth[p]));  // clear of the silhouette: a miss
        continue;
      }
      const double t = raySphere(o, {0, 1, 0}, R);
      REQUIRE(std::isfinite(im.depth[p]));
      if (r2 <= 0.5 * R * R) CHECK(im.depth[p] == Approx(t).margin(kDepthTolerance));
      const Vec3 hitPoint{im.position[3 * p], im.position[3 * p + 1], im.position[3 * p + 2]};
      CHECK(length(hitPoint) == Approx(R).margin(kRadiusTolerance));
      // position = o + depth d: the AOVs agree with each other and with the camera model.
      CHECK(length(hitPoint - (o + Vec3{0, 1, 0} * im.depth[p])) < 1e-5);
      const Vec3 exact = normalize(hitPoint);  // outward, and it faces the camera on the front half
      const Vec3 n{im.normal[3 * p], im.normal[3 * p + 1], im.normal[3 * p + 2]};
      CHECK(length(n - exact) < kNormalTolerance);
      CHECK(im.rgba[4 * p + 3] == 1.0f);
      ++hits;
    }
  // Pixels inside r^2 < 0.95 R^2: 48^2 * pi * 0.95 R^2 / 2^2 = 619.
  CHECK(hits > 580);
  CHECK(result.stats.activeCells > 0);
  CHECK(result.stats.bvhBytes > 0);
  CHECK(result.stats.rays == uint64_t(im.width) * im.height);
}

TEST_CASE("Perspective sphere: depths along the pinned camera rays", "[render]") {
  const double R = 0.6;
  SceneDesc scene = sphereScene(33, 40);
  scene.camera.type = CameraType::Perspective;
  scene.camera.eye = {0.3, -3, 0.2};
  scene.camera.lookAt = {0, 0, 0};
  scene.camera.fov = 30;
  Renderer renderer(scene);
  const RenderImage im = renderer.render().image;
  const Vec3 eye = scene.camera.eye;
  const Vec3 forward = normalize(scene.camera.lookAt - eye);
  const Vec3 right = normalize(cross(forward, scene.camera.up));
  const Vec3 up = cross(right, forward);
  const double tanHalf = std::tan(15.0 * std::numbers::pi / 180.0);
  int hits = 0;
  for (int y = 0; y < im.height; ++y)
    for (int x = 0; x < im.width; ++x) {
      const double u = (2.0 * (x + 0.5) / im.width - 1.0) * tanHalf, v = (1.0 - 2.0 * (y + 0.5) / im.height) * tanHalf;
      const Vec3 d = normalize(forward + right * u + up * v);
      const double t = raySphere(eye, d, R);
      // Keep away from the silhouette, where the surface is tangent to the ray.
      const double b = dot(eye, d), closest2 = dot(eye, eye) - b * b;
      if (!(closest2 < 0.5 * R * R)) continue;
      const std::size_t p = std::size_t(y) * im.width + x;
      CHECK(im.depth[p] == Approx(t).margin(kDepthTolerance));
      ++hits;
    }
  CHECK(hits > 100);
}

TEST_CASE("Rays exactly along cell faces, edges and corners leave no holes", "[render]") {
  // 33 samples on [-1,1]: grid lines at -1 + i/16, all exact binary fractions. An orthographic
  // camera 32 pixels wide over 2 units with its eye shifted by half a pixel puts every pixel
  // centre ray on a line x = -1 + i/16, z = 1 - j/16: along a cell edge, through cell corners.
  const double R = 0.6;
  SceneDesc scene = sphereScene(33, 32);
  scene.camera.eye = {-1.0 / 32, -4, 1.0 / 32};
  scene.camera.lookAt = {-1.0 / 32, 0, 1.0 / 32};
  const RenderImage onGrid = Renderer(scene).render().image;
  // The same picture nudged off the grid by 1e-4 units.
  scene.camera.eye = scene.camera.eye + Vec3{1e-4, 0, -1e-4};
  scene.camera.lookAt = scene.camera.lookAt + Vec3{1e-4, 0, -1e-4};
  const RenderImage nudged = Renderer(scene).render().image;
  int onEdgeHits = 0;
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 32; ++x) {
      const Vec3 o{-1.0 + x / 16.0, -4, 1.0 - y / 16.0};
      const double r2 = o.x * o.x + o.z * o.z;
      const std::size_t p = std::size_t(y) * 32 + x;
      if (r2 < 0.95 * R * R) {
        REQUIRE(std::isfinite(onGrid.depth[p]));  // a hole would be +inf
        if (r2 <= 0.5 * R * R) CHECK(onGrid.depth[p] == Approx(raySphere(o, {0, 1, 0}, R)).margin(kDepthTolerance));
        CHECK(onGrid.depth[p] == Approx(nudged.depth[p]).margin(1e-3));
        ++onEdgeHits;
      }
    }
  CHECK(onEdgeHits > 200);
}

TEST_CASE("Anisotropic spacing and an oblique direction: hits lie on the analytic surface", "[render]") {
  // A sphere of radius 0.5 about c, sampled on a rotated, anisotropic, flipped grid.
  const Vec3 c{10, -5, 3};
  const double R = 0.5;
  const double a = 0.5, ca = std::cos(a), sa = std::sin(a);
  // Rotation about z by a, then the z axis flipped (det -1): columns are the index axes.
  const auto volume = sphereOnGrid(c, R, Mat3::fromColumns({ca, sa, 0}, {-sa, ca, 0}, {0, 0, -1}));
  const SceneDesc scene = sphereOnGridScene(c, 40);
  const RenderImage im = Renderer(scene, volume).render().image;
  int hits = 0;
  for (std::size_t p = 0; p < std::size_t(im.width) * im.height; ++p) {
    if (!std::isfinite(im.depth[p])) continue;
    const Vec3 hit{im.position[3 * p], im.position[3 * p + 1], im.position[3 * p + 2]};
    CHECK(length(hit - c) == Approx(R).margin(kRadiusTolerance));
    const Vec3 n{im.normal[3 * p], im.normal[3 * p + 1], im.normal[3 * p + 2]};
    // Front half: the outward normal faces the camera; world normal through the inverse transpose.
    if (dot(normalize(hit - c), normalize(scene.camera.eye - hit)) > 0.3)
      CHECK(length(n - normalize(hit - c)) < 2e-2);
    ++hits;
  }
  // The sphere subtends 2 asin(R / |eye - c|) of the 25 degree view: about half the image width.
  CHECK(hits > 200);
}

TEST_CASE("An isovalue outside the data range renders background with a warning", "[render]") {
  SceneDesc scene = sphereScene(17, 16);
  scene.surfaces[0].iso = 5.0;  // R - r lies in [0.6 - sqrt(3), 0.6]
  CerrCapture capture;
  Renderer renderer(scene);
  const RenderImage im = renderer.render().image;
  CHECK(capture.text.str().find("warning") != std::string::npos);
  CHECK(capture.text.str().find("outside") != std::string::npos);
  for (std::size_t p = 0; p < 16 * 16; ++p) {
    CHECK(im.rgba[4 * p + 0] == float(scene.background.x));
    CHECK(im.rgba[4 * p + 3] == 0.0f);
    CHECK(std::isinf(im.depth[p]));
    CHECK(im.cell[3 * p] == -1);
  }
}

TEST_CASE("The same bytes for one and two threads, with jitter, shadows, AO and translucency", "[render]") {
  SceneDesc scene = sphereScene(21, 40);
  scene.volume.generator->kind = "torus";
  scene.camera.type = CameraType::Auto;
  scene.camera.elevation = 40;
  scene.surfaces = {SurfaceDesc{}, SurfaceDesc{}};
  scene.surfaces[0].iso = -0.05;
  scene.surfaces[0].opacity = 0.4;
  scene.surfaces[1].iso = 0.1;
  scene.shadows = true;
  scene.lights = {LightDesc{}, LightDesc{LightType::Directional, {0.3, 0.5, -1}, {1, 1, 1}, 0.7}};
  scene.ambientOcclusion.samples = 2;
  scene.ambientOcclusion.radius = 0.3;
  scene.image.samplesPerPixel = 3;
  scene.threads = 1;
  const RenderResult one = Renderer(scene).render();
  scene.threads = 2;
  Renderer two(scene);
  int progressCalls = 0;
  const RenderResult second = two.render([&](int done, int total) {
    ++progressCalls;
    CHECK(done <= total);
  });
  CHECK(progressCalls == 9);  // 40x40 in 16x16 tiles
  REQUIRE(one.image.rgba.size() == second.image.rgba.size());
  CHECK(std::memcmp(one.image.rgba.data(), second.image.rgba.data(), one.image.rgba.size() * sizeof(float)) == 0);
  CHECK(std::memcmp(one.image.depth.data(), second.image.depth.data(), one.image.depth.size() * sizeof(float)) == 0);
  CHECK(one.stats.rays == second.stats.rays);
  CHECK(one.stats.callbacks == second.stats.callbacks);
  // Rays through active cells that miss the sphere are settled by the float pass, which also
  // isolates the roots of most that hit it (the point values certify them): not every callback
  // is a float reject, and some roots are the float pass's.
  CHECK(one.stats.floatRejects > 0);
  CHECK(one.stats.floatRejects < one.stats.callbacks);
  CHECK(one.stats.floatRoots > 0);
  CHECK(one.stats.floatRoots <= one.stats.callbacks - one.stats.floatRejects);
}

TEST_CASE("Clipping planes and boxes cut the ray before traversal", "[render]") {
  const double R = 0.6;
  SceneDesc scene = sphereScene(33, 32);
  // Keep y >= 0 (n = (0,1,0), d = 0): the front half of the sphere is cut away, the ray enters
  // the solid at y = 0 and the first crossing is the back wall at y = +sqrt(R^2 - x^2 - z^2).
  scene.clip.planes = {{0, 1, 0, 0}};
  const RenderImage im = Renderer(scene).render().image;
  int checked = 0;
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 32; ++x) {
      const Vec3 o{2.0 * (x + 0.5) / 32 - 1.0, -4.0, 1.0 - 2.0 * (y + 0.5) / 32};
      const double r2 = o.x * o.x + o.z * o.z;
      if (r2 > 0.5 * R * R) continue;
      CHECK(im.depth[std::size_t(y) * 32 + x] == Approx(4.0 + std::sqrt(R * R - r2)).margin(kDepthTolerance));
      ++checked;
    }
  CHECK(checked > 120);  // 32^2 * pi * 0.5 R^2 / 4 = 145
  // A box that excludes the whole sphere leaves only background.
  scene.clip.planes.clear();
  scene.clip.box = std::array<Vec3, 2>{Vec3{0.7, -1, -1}, Vec3{1, 1, 1}};
  const RenderImage empty = Renderer(scene).render().image;
  for (float d : empty.depth) CHECK(std::isinf(d));
}

TEST_CASE("Translucent surfaces composite front to back", "[render]") {
  SceneDesc scene = sphereScene(33, 16);
  scene.background = {0, 0, 0};
  scene.surfaces[0].opacity = 0.5;
  const RenderImage im = Renderer(scene).render().image;
  // The centre ray meets the sphere twice (front and back), each with opacity 0.5: 1 - 0.5^2.
  const std::size_t centre = 8 * 16 + 8;
  CHECK(im.rgba[4 * centre + 3] == Approx(0.75).margin(1e-6));
  // AOVs fall back to the first hit when no surface is opaque.
  CHECK(im.depth[centre] == Approx(4.0 - std::sqrt(0.36 - 2 * (1.0 / 16) * (1.0 / 16))).margin(kDepthTolerance));
}

TEST_CASE("AOVs do not depend on the sample count: the pixel-centre ray's first opaque hit", "[render]") {
  // Nested translucent and opaque spheres: the AOV must be the opaque inner one at any spp (at
  // spp > 1 the unjittered centre ray is walked apart from the jittered samples).
  SceneDesc scene = sphereScene(33, 24);
  scene.surfaces = {SurfaceDesc{}, SurfaceDesc{}};
  scene.surfaces[0].iso = 0.0;  // R = 0.6, translucent
  scene.surfaces[0].opacity = 0.4;
  scene.surfaces[1].iso = 0.3;  // R - r = 0.3: the opaque sphere of radius 0.3 inside
  const RenderImage one = Renderer(scene).render().image;
  scene.image.samplesPerPixel = 4;
  const RenderImage four = Renderer(scene).render().image;
  int opaqueHits = 0;
  for (std::size_t p = 0; p < one.depth.size(); ++p) {
    CHECK(one.depth[p] == four.depth[p]);  // both inf, or bit-identical hits
    for (int k = 0; k < 3; ++k) {
      CHECK(one.normal[3 * p + k] == four.normal[3 * p + k]);
      CHECK(one.cell[3 * p + k] == four.cell[3 * p + k]);
    }
    // Where the ray meets the inner sphere the AOV lies on it (|p| = 0.3), not on the outer one.
    const Vec3 hit{one.position[3 * p], one.position[3 * p + 1], one.position[3 * p + 2]};
    if (std::isfinite(one.depth[p]) && length(hit) < 0.45) {
      ++opaqueHits;
      CHECK(length(hit) == Approx(0.3).margin(1e-3));
    }
  }
  CHECK(opaqueHits > 30);  // the inner disc: 24^2 pi 0.3^2 / 4 = 41 pixel centres, about
}

TEST_CASE("Mesh surfaces: marching cubes drawn as Embree triangles in world space", "[render]") {
  const double R = 0.6;
  SceneDesc scene = sphereScene(33, 32);
  scene.surfaces[0].geometry = SurfaceGeometry::Mesh;
  scene.mesh.refine = 1;
  const RenderImage im = Renderer(scene).render().image;
  int hits = 0;
  for (std::size_t p = 0; p < std::size_t(32) * 32; ++p) {
    if (!std::isfinite(im.depth[p])) continue;
    const Vec3 hit{im.position[3 * p], im.position[3 * p + 1], im.position[3 * p + 2]};
    // A flat triangle spanning at most a cell diagonal h sqrt 3 (h = 1/16) sits up to
    // 3 h^2 / (8 R) = 2.4e-3 inside the sphere; the spline's own error adds kRadiusTolerance.
    CHECK(length(hit) == Approx(R).margin(kRadiusTolerance + 2.5e-3));
    const Vec3 n{im.normal[3 * p], im.normal[3 * p + 1], im.normal[3 * p + 2]};
    CHECK(dot(n, normalize(hit)) > 0.98);  // smooth vertex normals, outward, facing the camera
    CHECK(im.cell[3 * p] == -1);           // meshes carry no cell
    ++hits;
  }
  CHECK(hits > 150);  // 32^2 pi R^2 / 4 = 290 pixels, minus the silhouette ring
}

TEST_CASE("Every reconstruction renders its own surface: hits are roots of that field", "[render]") {
  // The hit of each pixel must be a root of the field the scene asks for, evaluated independently
  // by SplineField at the hit's position (a root finder fed another reconstruction's patches would
  // miss by ~1e-3 in value here), and lie near the sphere by that reconstruction's own error:
  // O(h^4) interpolating, a shift h^2 / (3 R) = 2.2e-3 approximating, O(h^2) ~ 2.5e-3 trilinear.
  const double R = 0.6;
  GeneratorOptions g;
  g.kind = "sphere";
  g.size = 33;
  g.radius = R;
  const auto volume = std::make_shared<Volume>(generateVolume(g));
  const Affine indexFromWorld = volume->indexFromWorld();
  for (Reconstruction recon : {Reconstruction::BSplineInterp, Reconstruction::BSplineApprox, Reconstruction::Trilinear}) {
    SceneDesc scene = sphereScene(33, 40);
    scene.volume.reconstruction = recon;
    const RenderImage im = Renderer(scene, volume).render().image;
    const SplineField field(volume, recon);
    int hits = 0;
    double worstValue = 0, worstRadius = 0;
    for (std::size_t p = 0; p < im.depth.size(); ++p) {
      if (!std::isfinite(im.depth[p])) continue;
      ++hits;
      const Vec3 world{im.position[3 * p], im.position[3 * p + 1], im.position[3 * p + 2]};
      worstValue = std::max(worstValue, std::abs(field.value(indexFromWorld.point(world))));
      worstRadius = std::max(worstRadius, std::abs(length(world) - R));
    }
    CAPTURE(int(recon), hits, worstValue, worstRadius);
    CHECK(hits > 420);  // the disc of radius R in the 2 x 2 view: 40^2 pi R^2 / 4 = 452 pixels
    CHECK(worstValue < 1e-5);
    CHECK(worstRadius < (recon == Reconstruction::BSplineInterp ? 1e-3 : 5e-3));
  }
}

}  // namespace isospline::test
