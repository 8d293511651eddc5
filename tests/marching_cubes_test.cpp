#include <catch2/catch.hpp>
#include <tbb/task_arena.h>

#include <random>

#include "isospline/marching_cubes.h"
#include "mesh_test_util.h"

using namespace isospline;
using namespace isospline::testing;

namespace {

double sphere(const Vec3& p) { return 0.6 - length(p); }
double torus(const Vec3& p) {
  const double ring = std::sqrt(p.x * p.x + p.y * p.y) - 0.55;
  return 0.25 - std::sqrt(ring * ring + p.z * p.z);
}

}  // namespace

TEST_CASE("samples path: sphere is closed, outward, with area and volume converging", "[marching_cubes]") {
  const double r = 0.6;
  double previousAreaError = 1e9, previousVolumeError = 1e9;
  for (int64_t n : {24, 48}) {
    const TriangleMesh mesh = marchingCubesSamples(sampledVolume(n, sphere), 0.0);
    REQUIRE(!mesh.triangles.empty());
    const MeshTopology t = topology(mesh);
    CHECK(t.closedAndOriented());
    const double areaError = std::abs(area(mesh) / (4 * kPi * r * r) - 1);
    const double volumeError = std::abs(signedVolume(mesh) / (4.0 / 3.0 * kPi * r * r * r) - 1);
    CHECK(signedVolume(mesh) > 0);  // outward winding
    // Linear interpolation of a distance field: O(h^2) relative errors, h = 2/(n-1).
    const double h = 2.0 / double(n - 1);
    CHECK(areaError < 4 * h * h / (r * r));
    CHECK(volumeError < 4 * h * h / (r * r));
    CHECK(areaError < previousAreaError);
    CHECK(volumeError < previousVolumeError);
    previousAreaError = areaError;
    previousVolumeError = volumeError;
    // Vertex normals from central differences point away from the centre and are unit.
    std::size_t inward = 0;
    for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
      const Vec3 n3{mesh.normals[i][0], mesh.normals[i][1], mesh.normals[i][2]};
      if (dot(n3, vertex(mesh, uint32_t(i))) <= 0 || std::abs(length(n3) - 1) > 1e-5) ++inward;
      CHECK(std::abs(length(vertex(mesh, uint32_t(i))) - r) < 0.25 * h);
    }
    CHECK(inward == 0);
  }
}

TEST_CASE("samples path: torus volume and area", "[marching_cubes]") {
  const TriangleMesh mesh = marchingCubesSamples(sampledVolume(64, torus), 0.0);
  CHECK(topology(mesh).closedAndOriented());
  const double R = 0.55, r = 0.25;
  CHECK(area(mesh) == Approx(4 * kPi * kPi * R * r).epsilon(0.01));
  CHECK(signedVolume(mesh) == Approx(2 * kPi * kPi * R * r * r).epsilon(0.01));
}

TEST_CASE("ambiguous configurations stay closed and consistently oriented", "[marching_cubes]") {
  SECTION("checkerboard: every face ambiguous, exact saddle ties") {
    Volume v;
    v.allocate({9, 9, 9});
    for (int64_t k = 1; k < 8; ++k)
      for (int64_t j = 1; j < 8; ++j)
        for (int64_t i = 1; i < 8; ++i) v.at(i, j, k) = ((i + j + k) % 2) ? 1.0f : -1.0f;
    for (float& s : v.samples)
      if (s == 0) s = -1;
    const TriangleMesh mesh = marchingCubesSamples(v, 0.0);
    CHECK(!mesh.triangles.empty());
    CHECK(topology(mesh).closedAndOriented());
    CHECK(signedVolume(mesh) > 0);
  }
  SECTION("perturbed checkerboards and random volumes, both face decisions") {
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> u(-1, 1);
    for (int trial = 0; trial < 200; ++trial) {
      Volume v;
      v.allocate({6, 6, 6});
      for (float& s : v.samples) s = -1;  // outside border: closed meshes
      const bool checker = trial % 2 == 0;
      for (int64_t k = 1; k < 5; ++k)
        for (int64_t j = 1; j < 5; ++j)
          for (int64_t i = 1; i < 5; ++i)
            v.at(i, j, k) = checker ? (((i + j + k) % 2) ? 1.0f : -1.0f) * (0.2f + std::abs(u(rng))) : u(rng);
      const TriangleMesh mesh = marchingCubesSamples(v, 0.0);
      const MeshTopology t = topology(mesh);
      INFO("trial " << trial << " boundary " << t.boundaryEdges << " mis " << t.misorientedEdges << " degenerate " << t.degenerateTriangles);
      CHECK(t.closedAndOriented());
      if (!mesh.triangles.empty()) CHECK(signedVolume(mesh) > 0);
    }
  }
  SECTION("saddle: f = x y - z through the middle of a cell") {
    const TriangleMesh mesh = marchingCubesSamples(sampledVolume(9, [](const Vec3& p) {
      const double inner = p.x * p.y - 0.3 * p.z;
      return std::min(inner, 0.9 - length(p));  // bounded so the sheet closes inside the box
    }), 0.0);
    CHECK(topology(mesh).closedAndOriented());
  }
}

TEST_CASE("a surface leaving the volume is open but consistently oriented", "[marching_cubes]") {
  const TriangleMesh mesh = marchingCubesSamples(sampledVolume(16, [](const Vec3& p) { return 1.2 - length(p); }), 0.0);
  const MeshTopology t = topology(mesh);
  CHECK(t.boundaryEdges > 0);
  CHECK(t.misorientedEdges == 0);
}

TEST_CASE("flipped and anisotropic grids stay outward in world space", "[marching_cubes]") {
  for (const Mat3& direction : {Mat3::diagonal({-1, 1, 1}), Mat3::fromColumns({0, 1, 0}, {1, 0, 0}, {0, 0, -1}),
                                Mat3::identity()}) {
    Volume v;
    v.allocate({30, 24, 20});
    v.spacing = {0.06, 0.075, 0.09};
    v.direction = direction;
    // Centre the grid on the world origin.
    const Vec3 half = v.worldFromIndex().vector({14.5, 11.5, 9.5});
    v.origin = -half;
    for (int64_t k = 0; k < 20; ++k)
      for (int64_t j = 0; j < 24; ++j)
        for (int64_t i = 0; i < 30; ++i)
          v.at(i, j, k) = float(sphere(v.worldFromIndex().point({double(i), double(j), double(k)})));
    const TriangleMesh mesh = marchingCubesSamples(v, 0.0);
    CHECK(topology(mesh).closedAndOriented());
    CHECK(signedVolume(mesh) == Approx(4.0 / 3.0 * kPi * 0.216).epsilon(0.03));
    std::size_t inward = 0;
    for (std::size_t i = 0; i < mesh.vertices.size(); ++i)
      if (dot(Vec3{mesh.normals[i][0], mesh.normals[i][1], mesh.normals[i][2]}, vertex(mesh, uint32_t(i))) <= 0) ++inward;
    CHECK(inward == 0);
  }
}

TEST_CASE("the mesh does not depend on the thread count", "[marching_cubes]") {
  const Volume v = sampledVolume(40, torus);
  TriangleMesh one, two;
  tbb::task_arena(1).execute([&] { one = marchingCubesSamples(v, 0.0); });
  tbb::task_arena(2).execute([&] { two = marchingCubesSamples(v, 0.0); });
  CHECK(one.vertices == two.vertices);
  CHECK(one.triangles == two.triangles);
}

TEST_CASE("one vertex per crossed grid edge", "[marching_cubes]") {
  const Volume v = sampledVolume(20, sphere);
  std::size_t crossed = 0;
  const auto& n = v.dims;
  for (int64_t k = 0; k < n[2]; ++k)
    for (int64_t j = 0; j < n[1]; ++j)
      for (int64_t i = 0; i < n[0]; ++i) {
        const bool in = v.at(i, j, k) > 0;
        if (i + 1 < n[0] && in != (v.at(i + 1, j, k) > 0)) ++crossed;
        if (j + 1 < n[1] && in != (v.at(i, j + 1, k) > 0)) ++crossed;
        if (k + 1 < n[2] && in != (v.at(i, j, k + 1) > 0)) ++crossed;
      }
  CHECK(marchingCubesSamples(v, 0.0).vertices.size() == crossed);
}
