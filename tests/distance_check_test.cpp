#include <catch2/catch.hpp>

#include "isospline/marching_cubes.h"
#include "isospline/mesh/distance_check.h"
#include "mesh_test_util.h"

using namespace isospline;
using namespace isospline::testing;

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
