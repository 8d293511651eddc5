// The second phase of a hit (render/surface.h): the point on the ray, the normal by the estimator
// turned outward then towards the viewer, the secondary-ray epsilon; meshes interpolate their
// vertex normals or use the face normal.
#include <catch2/catch.hpp>

#include <cmath>
#include <memory>

#include "isospline/field/spline_field.h"
#include "isospline/render/surface.h"
#include "isospline/volume/generators.h"

namespace isospline::test {

namespace {

std::shared_ptr<const Volume> sphereVolume() {
  GeneratorOptions g;
  g.kind = "sphere";
  g.size = 33;  // spacing 1/16
  return std::make_shared<Volume>(generateVolume(g));
}

}  // namespace

TEST_CASE("implicit hits: point on the ray, unit normal facing the viewer, epsilon of the voxel", "[surface]") {
  const SplineField field(sphereVolume(), Reconstruction::BSplineInterp);
  for (double side : {-1.0, 1.0}) {
    // From outside (side -1: the ray runs +y and meets the front at y = -0.6), and from inside
    // the sphere looking out (the ray starts at the centre).
    const Ray ray = side < 0 ? Ray{{0.1, -3, 0.05}, {0, 1, 0}} : Ray{{0.1, 0, 0.05}, {0, 1, 0}};
    const double y = side < 0 ? -std::sqrt(0.36 - 0.01 - 0.0025) : std::sqrt(0.36 - 0.01 - 0.0025);
    const double t = y - ray.origin.y;
    const SurfaceHit hit = implicitSurfaceHit(field, NormalMode::Analytic, ray, t, 3, {1, 2, 3});
    CHECK(hit.surface == 3);
    CHECK(hit.cell == std::array<int32_t, 3>{1, 2, 3});
    CHECK(hit.position.y == Approx(y));
    CHECK(length(hit.normal) == Approx(1.0));
    CHECK(dot(hit.normal, ray.direction) < 0);  // faces the incoming ray either way
    // The sphere's normal is radial: at the point, +-p/|p|.
    const Vec3 radial = normalize(hit.position);
    CHECK(std::abs(dot(hit.normal, radial)) == Approx(1.0).margin(1e-4));
    // 1e-3 of the 1/16 voxel edge.
    CHECK(hit.epsilon == Approx(1e-3 / 16).margin(1e-9));
  }
}

TEST_CASE("mesh hits: smooth normals interpolate, flat normals are the face's", "[surface]") {
  const SplineField field(sphereVolume(), Reconstruction::BSplineInterp);
  TriangleMesh mesh;
  mesh.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  mesh.normals = {{0, 0, 1}, {1, 0, 0}, {0, 1, 0}};
  mesh.triangles = {{0, 1, 2}};
  const Ray down{{0.25, 0.25, 2}, {0, 0, -1}};
  const SurfaceHit flat = meshSurfaceHit(mesh, false, field, down, 2.0, 0, 0.25f, 0.25f, 1);
  CHECK(flat.normal.z == Approx(1.0));  // CCW from +z, and facing the ray coming down
  const SurfaceHit smooth = meshSurfaceHit(mesh, true, field, down, 2.0, 0, 0.25f, 0.25f, 1);
  // (1 - u - v) n0 + u n1 + v n2 = (0.25, 0.25, 0.5), normalised.
  const Vec3 expected = normalize(Vec3{0.25, 0.25, 0.5});
  CHECK(smooth.normal.x == Approx(expected.x));
  CHECK(smooth.normal.y == Approx(expected.y));
  CHECK(smooth.normal.z == Approx(expected.z));
  CHECK(smooth.position.z == Approx(0.0).margin(1e-12));
  // Seen from below, the face normal turns to face that ray.
  const Ray up{{0.25, 0.25, -2}, {0, 0, 1}};
  CHECK(meshSurfaceHit(mesh, false, field, up, 2.0, 0, 0.25f, 0.25f, 1).normal.z == Approx(-1.0));
}

}  // namespace isospline::test
