#include <catch2/catch.hpp>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "isospline/mesh/marching_cubes.h"
#include "isospline/mesh/cgal/distance_check.h"
#include "support/mesh_test_util.h"

namespace isospline::test {

TEST_CASE("summary statistics", "[distance_check]") {
  std::vector<double> v;
  for (int i = 1; i <= 100; ++i) v.push_back(i);
  v.push_back(std::numeric_limits<double>::quiet_NaN());
  const mesh::DistanceStats s = mesh::summarize(v);
  CHECK(s.count == 100);
  CHECK(s.mean == Approx(50.5));
  CHECK(s.rms == Approx(std::sqrt(101.0 * 201.0 / 6.0)));  // sum i^2 = n(n+1)(2n+1)/6
  CHECK(s.p95 == 95);
  CHECK(s.max == 100);
  CHECK(mesh::summarize({}).count == 0);
}

TEST_CASE("AABB distances to a meshed sphere and Hausdorff between two spheres", "[distance_check]") {
  const double r = 0.6;
  const TriangleMesh mesh = marchingCubesSamples(sampledVolume(48, [&](const Vec3& p) { return r - length(p); }), 0.0);
  const mesh::PointToMeshDistance distance(mesh);
  // Points on rays from the centre: the distance to the polyhedron is |d - r| up to the chord
  // error of the mesh, about h^2 / (8 r) with h = 2/47 (and below a tenth of a voxel).
  const double h = 2.0 / 47.0;
  std::vector<Vec3> points;
  for (double d : {0.0, 0.3, 0.9, 1.5})
    for (const Vec3& u : {Vec3{1, 0, 0}, normalize(Vec3{1, 2, 3}), normalize(Vec3{-1, 1, -0.5})}) points.push_back(u * d);
  const std::vector<double> got = distance.distances(points);
  for (std::size_t i = 0; i < points.size(); ++i) CHECK(std::abs(got[i] - std::abs(length(points[i]) - r)) < 0.1 * h);
  // Two sphere meshes of radii 0.6 and 0.5: Hausdorff 0.1 (plus mesh error).
  const TriangleMesh smaller =
      marchingCubesSamples(sampledVolume(48, [](const Vec3& p) { return 0.5 - length(p); }), 0.0);
  const double hd = mesh::approximateHausdorff(mesh, smaller, 0.02);
  CHECK(std::abs(hd - 0.1) < 0.1 * h + 0.002);
}

TEST_CASE("compare: sphere scene distances fall below the chord-error bound of each refinement", "[distance_check][cli]") {
  const auto dir = std::filesystem::temp_directory_path() / "isospline_compare_test";
  std::filesystem::create_directories(dir);
  const std::string scene = (dir / "sphere.json").string(), report = (dir / "report.json").string();
  std::ofstream(scene) << R"({"volume": {"generator": "sphere", "size": 32, "radius": 0.6},
    "surfaces": [{"iso": 0.0}],
    "camera": {"type": "perspective", "eye": [0, -4, 1.5], "look_at": [0, 0, 0], "fov": 30},
    "image": {"width": 64, "height": 64}})";
  const std::string command = std::string(ISOSPLINE_EXE) + " compare " + scene + " --refine 1,2,4 --report " + report +
                              " > " + (dir / "out.txt").string() + " 2>&1";
  REQUIRE(std::system(command.c_str()) == 0);
  const nlohmann::json j = nlohmann::json::parse(std::ifstream(report));
  REQUIRE(j.size() == 3);
  // A chord of length d on a circle of radius r (voxels) is at most d^2 / (8 r) from it; mesh
  // triangles span up to sqrt(3)/R voxels, so distances stay below 3 / (8 r R^2); twice that as bound.
  const double rVoxels = 0.6 / (2.0 / 31.0);
  for (const auto& row : j) {
    const int refine = row["refine"];
    const double bound = 6.0 / (8.0 * rVoxels * refine * refine);
    INFO("refine " << refine << " bound " << bound);
    CHECK(row["mesh_to_implicit"]["voxels"]["max"].get<double>() < bound);
    CHECK(row["implicit_to_mesh"]["voxels"]["max"].get<double>() < bound);
    CHECK(row["hausdorff"]["voxels"].get<double>() < bound);
    CHECK(row["image_mismatch_fraction"].get<double>() < 0.02);
    CHECK(row["image_normal_deg"]["mean"].get<double>() < 1.0);
    for (const char* key : {"refine", "mesh_to_implicit", "implicit_to_mesh", "hausdorff", "image_depth",
                            "image_normal_deg", "image_mismatch_fraction"})
      CHECK(row.contains(key));
  }
  std::filesystem::remove_all(dir);
}

}  // namespace isospline::test
