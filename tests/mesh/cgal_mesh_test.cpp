#include <catch2/catch.hpp>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "isospline/core/error.h"
#include "isospline/mesh/marching_cubes.h"
#include "isospline/mesh/cgal/cgal_mesh.h"
#include "support/mesh_test_util.h"

namespace isospline::test {

TEST_CASE("CGAL: a sampled sphere is valid, closed, outward, not self-intersecting", "[cgal_mesh]") {
  const double r = 0.6;
  const TriangleMesh mesh = marchingCubesSamples(sampledVolume(32, [&](const Vec3& p) { return r - length(p); }), 0.0);
  const mesh::MeshCheck check = mesh::checkMesh(mesh, true);
  CHECK(check.valid);
  CHECK(check.rejectedTriangles == 0);
  CHECK(check.closed);
  CHECK(check.borderEdges == 0);
  CHECK(check.components == 1);
  REQUIRE(check.outward);
  CHECK(*check.outward);
  REQUIRE(check.selfIntersecting);
  CHECK(!*check.selfIntersecting);
  CHECK(check.area == Approx(4 * kPi * r * r).epsilon(0.02));
  REQUIRE(check.volume);
  CHECK(*check.volume == Approx(4.0 / 3.0 * kPi * r * r * r).epsilon(0.02));
  // CGAL's measures agree with the direct sums.
  CHECK(check.area == Approx(area(mesh)).epsilon(1e-9));
  CHECK(*check.volume == Approx(signedVolume(mesh)).epsilon(1e-9));
}

TEST_CASE("CGAL: inverted winding is reported as not outward", "[cgal_mesh]") {
  TriangleMesh mesh = marchingCubesSamples(sampledVolume(16, [](const Vec3& p) { return 0.6 - length(p); }), 0.0);
  for (auto& t : mesh.triangles) std::swap(t[1], t[2]);
  const mesh::MeshCheck check = mesh::checkMesh(mesh);
  REQUIRE(check.outward);
  CHECK(!*check.outward);
  CHECK(*check.volume < 0);
}

TEST_CASE("CGAL: two spheres are two components; an open surface has no volume", "[cgal_mesh]") {
  const TriangleMesh two = marchingCubesSamples(sampledVolume(24, [](const Vec3& p) {
    return std::max(0.3 - length(p - Vec3{0.45, 0, 0}), 0.3 - length(p + Vec3{0.45, 0, 0}));
  }), 0.0);
  CHECK(mesh::checkMesh(two).components == 2);
  const TriangleMesh open = marchingCubesSamples(sampledVolume(12, [](const Vec3& p) { return p.z; }), 0.0);
  const mesh::MeshCheck check = mesh::checkMesh(open);
  CHECK(!check.closed);
  CHECK(check.valid);
  CHECK(!check.volume);
  CHECK(!check.outward);
  CHECK(check.area == Approx(4.0).epsilon(1e-5));  // the plane z = 0 across [-1,1]^2
}

TEST_CASE("CGAL: export to every format, and bad extensions", "[cgal_mesh]") {
  const TriangleMesh mesh = marchingCubesSamples(sampledVolume(12, [](const Vec3& p) { return 0.6 - length(p); }), 0.0);
  const auto dir = std::filesystem::temp_directory_path() / "isospline_cgal_mesh_test";
  std::filesystem::create_directories(dir);
  for (const char* ext : {".ply", ".obj", ".off", ".stl"}) {
    const auto path = (dir / (std::string("sphere") + ext)).string();
    mesh::writeMesh(mesh, path);
    CHECK(std::filesystem::file_size(path) > 100);
  }
  // OFF is text: header, counts, then the vertices.
  std::ifstream off((dir / "sphere.off").string());
  std::string magic;
  std::size_t nv = 0, nf = 0;
  off >> magic >> nv >> nf;
  CHECK(magic == "OFF");
  CHECK(nv == mesh.vertices.size());
  CHECK(nf == mesh.triangles.size());
  CHECK_THROWS_AS(mesh::writeMesh(mesh, (dir / "sphere.xyz").string()), Error);
  CHECK_THROWS_AS(mesh::writeMesh(mesh, "/nonexistent-dir/sphere.ply"), Error);
  std::filesystem::remove_all(dir);
  // The check commands run before extracting: case-blind, nothing written.
  CHECK(mesh::checkMeshPath("out/Sphere.PLY") == ".ply");
  CHECK(mesh::checkMeshPath("sphere.stl") == ".stl");
  CHECK_THROWS_AS(mesh::checkMeshPath("sphere.xyz"), Error);
  CHECK_THROWS_AS(mesh::checkMeshPath("sphere"), Error);
}

}  // namespace isospline::test
