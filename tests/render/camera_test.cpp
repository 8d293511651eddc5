// The pinned camera model (docs/conventions.md, "Camera model") and the auto camera.
#include <catch2/catch.hpp>

#include <cmath>
#include <numbers>
#include <set>

#include "isospline/render/camera.h"
#include "isospline/core/error.h"

namespace isospline::test {

namespace {
const std::pair<Vec3, Vec3> kUnitBox{{-1, -1, -1}, {1, 1, 1}};
}

TEST_CASE("Perspective rays follow the pinned formula", "[camera]") {
  CameraDesc desc;
  desc.type = CameraType::Perspective;
  desc.eye = {0, -5, 0};
  desc.lookAt = {0, 0, 0};
  desc.up = {0, 0, 1};
  desc.fov = 90;  // tan_half = 1
  const Camera camera(desc, 4, 2, kUnitBox);
  // aspect 2. Pixel (0, 0) centre: u = (2 * 0.5/4 - 1) * 2 = -1.5, v = (1 - 2 * 0.5/2) = 0.5.
  // forward +y, right = forward x up = +x, up' = +z.
  const Ray r = camera.generate(0.5, 0.5);
  const Vec3 expected = normalize(Vec3{-1.5, 1, 0.5});
  CHECK(length(r.direction - expected) < 1e-12);
  CHECK(r.origin == desc.eye);
  // y = 0 is the top row: its rays point up (+z).
  CHECK(camera.generate(2, 0.5).direction.z > 0);
  CHECK(camera.generate(2, 1.5).direction.z < 0);
}

TEST_CASE("Orthographic rays are parallel, offset over the view height", "[camera]") {
  CameraDesc desc;
  desc.type = CameraType::Orthographic;
  desc.eye = {1, 2, 3};
  desc.lookAt = {1, 2, -7};  // looking down -z
  desc.up = {0, 1, 0};
  desc.height = 4;
  const Camera camera(desc, 10, 10, kUnitBox);
  // forward -z, right = (-z) x (+y) = +x, up' = right x forward = +y.
  const Ray r = camera.generate(9.5, 0.5);
  // u' = 2 * 9.5/10 - 1 = 0.9, v' = 1 - 2 * 0.5/10 = 0.9; offset (0.9, 0.9) * height/2 = 1.8.
  CHECK(length(r.origin - Vec3{2.8, 3.8, 3}) < 1e-12);
  CHECK(length(r.direction - Vec3{0, 0, -1}) < 1e-15);
}

TEST_CASE("Auto camera: azimuth 0 looks along +y from -y, zoom 1 fits the bounding sphere", "[camera]") {
  CameraDesc desc;
  desc.type = CameraType::Auto;
  desc.azimuth = 0;
  desc.elevation = 0;
  desc.fov = 40;
  desc.zoom = 1;
  const CameraDesc resolved = resolveAutoCamera(desc, 100, 50, kUnitBox);
  // Radius sqrt(3); the smaller half-fov is the vertical 20 degrees (aspect 2): D = R / sin 20.
  const double distance = std::sqrt(3.0) / std::sin(20.0 * std::numbers::pi / 180.0);
  CHECK(length(resolved.eye - Vec3{0, -distance, 0}) < 1e-12);
  CHECK(resolved.lookAt == Vec3{0, 0, 0});
  CHECK(resolved.up == Vec3{0, 0, 1});
  // Azimuth 90 turns counter-clockwise about +z: the eye moves to +x; elevation lifts it.
  desc.azimuth = 90;
  desc.elevation = 30;
  const CameraDesc turned = resolveAutoCamera(desc, 50, 50, {{0, 0, 0}, {2, 4, 6}});
  const Vec3 centre{1, 2, 3};
  const Vec3 towardsEye = normalize(turned.eye - centre);
  CHECK(towardsEye.x == Approx(std::cos(std::numbers::pi / 6)).margin(1e-12));
  CHECK(towardsEye.y == Approx(0).margin(1e-12));
  CHECK(towardsEye.z == Approx(0.5).margin(1e-12));
  // Zoom 2 halves the distance.
  desc.zoom = 2;
  const CameraDesc zoomed = resolveAutoCamera(desc, 50, 50, {{0, 0, 0}, {2, 4, 6}});
  CHECK(length(zoomed.eye - centre) == Approx(0.5 * length(turned.eye - centre)).epsilon(1e-12));
}

TEST_CASE("Degenerate cameras are errors, not NaN images", "[camera]") {
  CameraDesc desc;
  desc.type = CameraType::Perspective;
  desc.eye = {0, 0, 0};
  desc.lookAt = {0, 0, 0};
  CHECK_THROWS_AS(Camera(desc, 8, 8, kUnitBox), Error);
  desc.lookAt = {0, 0, 5};
  desc.up = {0, 0, 1};
  CHECK_THROWS_AS(Camera(desc, 8, 8, kUnitBox), Error);
  desc.up = {0, 1, 0};
  desc.fov = 0;
  CHECK_THROWS_AS(Camera(desc, 8, 8, kUnitBox), Error);
}

TEST_CASE("Pixel samples: the centre at 1 spp, stratified and deterministic beyond", "[camera]") {
  CHECK(pixelSample(3, 7, 0, 1) == std::pair<double, double>{3.5, 7.5});
  std::set<std::pair<int, int>> strata;
  for (int s = 0; s < 4; ++s) {
    const auto [px, py] = pixelSample(3, 7, s, 4);
    CHECK(px >= 3);
    CHECK(px < 4);
    CHECK(py >= 7);
    CHECK(py < 8);
    strata.insert({int((px - 3) * 2), int((py - 7) * 2)});
  }
  CHECK(strata.size() == 4);  // one sample per 2x2 stratum
  CHECK(pixelRandom(1, 2, 3, 4) != pixelRandom(2, 1, 3, 4));
}

TEST_CASE("pixelRandom: distinct streams for every pixel, sample and dimension", "[camera]") {
  // AO draws dimensions 2 + 2 (k + samples * layer): dozens per sample. Any two (x, y, sample,
  // dimension) keys must give different numbers (53-bit values: a chance collision among these
  // 50k is ~1e-7), and the same key the same number.
  std::set<double> values;
  int keys = 0;
  for (int x = 0; x < 5; ++x)
    for (int y = 0; y < 5; ++y)
      for (int sample = 0; sample < 16; ++sample)
        for (int dimension = 0; dimension < 128; ++dimension, ++keys) {
          const double v = pixelRandom(x, y, sample, dimension);
          CHECK(v >= 0.0);
          CHECK(v < 1.0);
          values.insert(v);
        }
  CHECK(int(values.size()) == keys);
  CHECK(pixelRandom(4, 3, 2, 77) == pixelRandom(4, 3, 2, 77));
}

}  // namespace isospline::test

namespace isospline::test {

TEST_CASE("project is the inverse of generate (brick pixel windows rely on it)", "[camera]") {
  for (CameraType type : {CameraType::Perspective, CameraType::Orthographic}) {
    CameraDesc desc;
    desc.type = type;
    desc.eye = {1.5, -4, 2};
    desc.lookAt = {0.1, 0, -0.2};
    desc.up = {0, 0, 1};
    desc.fov = 40;
    desc.height = 3;
    const Camera camera(desc, 320, 200, kUnitBox);
    for (const auto& [px, py] : {std::pair{0.5, 0.5}, std::pair{319.5, 199.5}, std::pair{100.25, 37.75},
                                 std::pair{-20.0, 250.0}}) {
      const Ray r = camera.generate(px, py);
      for (double t : {0.5, 3.0, 40.0}) {
        const auto at = camera.project(r.origin + r.direction * t);
        REQUIRE(at);
        CHECK(at->first == Approx(px).margin(1e-9));
        CHECK(at->second == Approx(py).margin(1e-9));
      }
    }
    // Behind a perspective eye nothing projects.
    if (type == CameraType::Perspective) CHECK_FALSE(camera.project(desc.eye - camera.forward()));
  }
}

}  // namespace isospline::test
