#include <catch2/catch.hpp>
#include <tbb/task_arena.h>

#include <filesystem>
#include <memory>
#include <algorithm>
#include <map>
#include <random>
#include <set>
#include <tuple>

#include "isospline/core/error.h"
#include "isospline/volume/generators.h"
#include "isospline/mesh/marching_cubes.h"
#include "isospline/mesh/implicit_distance.h"
#include "isospline/field/spline_field.h"
#include "isospline/volume/volume_io.h"
#include "support/mesh_test_util.h"

namespace isospline::test {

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

// ---------------------------------------------------------------------------------------------
// The edge-based samples extractor against the slab sweep it replaced (marchingCubesSamplesReference)
// and against a brute-force list of the crossed edges. The two extractors number vertices in
// different orders, so meshes are compared as sets of triangles given by their vertex positions
// (each rotated to start at its smallest vertex, which keeps its winding).

namespace {

using Position = std::array<float, 3>;
using PositionTriangle = std::array<Position, 3>;

std::vector<PositionTriangle> canonicalTriangles(const TriangleMesh& mesh) {
  std::vector<PositionTriangle> out;
  out.reserve(mesh.triangles.size());
  for (const auto& t : mesh.triangles) {
    PositionTriangle p{mesh.vertices[t[0]], mesh.vertices[t[1]], mesh.vertices[t[2]]};
    const auto first = std::min_element(p.begin(), p.end()) - p.begin();
    std::rotate(p.begin(), p.begin() + first, p.end());
    out.push_back(p);
  }
  std::sort(out.begin(), out.end());
  return out;
}

// The same mesh up to vertex numbering: same triangles (same winding) on the same positions, each
// position carrying the same normal, and no vertex unused.
void requireSameMesh(const TriangleMesh& edges, const TriangleMesh& reference) {
  REQUIRE(edges.triangles.size() == reference.triangles.size());
  REQUIRE(edges.vertices.size() == reference.vertices.size());
  CHECK(canonicalTriangles(edges) == canonicalTriangles(reference));
  // As a multiset: where samples equal iso, several edges meet at one grid point (t = 0) and
  // their vertices share a position but not a normal.
  auto withNormals = [](const TriangleMesh& m) {
    std::vector<std::pair<Position, Position>> out;
    for (std::size_t i = 0; i < m.vertices.size(); ++i) out.emplace_back(m.vertices[i], m.normals[i]);
    std::sort(out.begin(), out.end());
    return out;
  };
  CHECK(withNormals(edges) == withNormals(reference));
  std::vector<int> uses(edges.vertices.size(), 0);
  for (const auto& t : edges.triangles)
    for (uint32_t id : t) {
      REQUIRE(id < edges.vertices.size());
      uses[id] = 1;
    }
  // Every vertex of the samples path is on some triangle (an edge vertex belongs to the cells
  // around its edge, a centre to its loop).
  CHECK(std::count(uses.begin(), uses.end(), 0) == 0);
}

// Brute force, independent of either extractor: the world positions of the linear-interpolation
// points of every grid edge whose end points lie on both sides of iso (inside: v > iso).
std::vector<Position> crossedEdgePoints(const Volume& v, double iso) {
  std::vector<Position> points;
  const Dims& n = v.dims;
  const Affine worldFromIndex = v.worldFromIndex();
  for (int64_t k = 0; k < n[2]; ++k)
    for (int64_t j = 0; j < n[1]; ++j)
      for (int64_t i = 0; i < n[0]; ++i)
        for (int axis = 0; axis < 3; ++axis) {
          std::array<int64_t, 3> q{i, j, k};
          if (++q[axis] >= n[axis]) continue;
          const double v0 = v.at(i, j, k), v1 = v.at(q[0], q[1], q[2]);
          if ((v0 > iso) == (v1 > iso)) continue;
          Vec3 p{double(i), double(j), double(k)};
          p[axis] += (iso - v0) / (v1 - v0);
          const Vec3 w = worldFromIndex.point(p);
          points.push_back({float(w.x), float(w.y), float(w.z)});
        }
  std::sort(points.begin(), points.end());
  return points;
}

// Edge vertices of `mesh` (every vertex but the loop centres, which sit at no grid edge): the
// vertices whose index-space position has at most one non-integer coordinate.
std::vector<Position> edgeVertexPositions(const TriangleMesh& mesh, const Volume& v) {
  std::vector<Position> out;
  const Affine indexFromWorld = v.worldFromIndex().inverse();
  for (const auto& p : mesh.vertices) {
    const Vec3 q = indexFromWorld.point({p[0], p[1], p[2]});
    int fractional = 0;
    for (int a = 0; a < 3; ++a) fractional += std::abs(q[a] - std::round(q[a])) > 1e-3;
    if (fractional <= 1) out.push_back(p);
  }
  std::sort(out.begin(), out.end());
  return out;
}

Volume noiseVolume(const Dims& dims, uint32_t seed, bool integers = false, bool outsideBorder = false) {
  Volume v;
  v.allocate(dims);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1, 1);
  std::uniform_int_distribution<int> level(0, 4);
  for (int64_t k = 0; k < dims[2]; ++k)
    for (int64_t j = 0; j < dims[1]; ++j)
      for (int64_t i = 0; i < dims[0]; ++i) {
        const bool border = i == 0 || j == 0 || k == 0 || i + 1 == dims[0] || j + 1 == dims[1] || k + 1 == dims[2];
        const float value = integers ? float(level(rng)) : u(rng);
        v.at(i, j, k) = outsideBorder && border ? -10.0f : value;
      }
  return v;
}

std::size_t countAmbiguousCells(const Volume& v, double iso) {
  std::size_t ambiguous = 0;
  const Dims& n = v.dims;
  for (int64_t k = 0; k + 1 < n[2]; ++k)
    for (int64_t j = 0; j + 1 < n[1]; ++j)
      for (int64_t i = 0; i + 1 < n[0]; ++i) {
        // An ambiguous z face: the inside corners on one diagonal only.
        const bool a = v.at(i, j, k) > iso, b = v.at(i + 1, j, k) > iso, c = v.at(i + 1, j + 1, k) > iso,
                   d = v.at(i, j + 1, k) > iso;
        if (a == c && b == d && a != b) ++ambiguous;
      }
  return ambiguous;
}

}  // namespace

TEST_CASE("edge-based samples path: the reference's mesh on analytic fields", "[marching_cubes][edges]") {
  struct Case {
    std::string name;
    Volume volume;
    double iso;
  };
  std::vector<Case> cases;
  cases.push_back({"sphere 33", sampledVolume(33, sphere), 0.0});
  cases.push_back({"torus 40", sampledVolume(40, torus), 0.0});
  {
    GeneratorOptions options;
    options.kind = "marschner-lobb";
    options.size = 41;
    cases.push_back({"marschner-lobb 41", generateVolume(options), 0.5});
  }
  cases.push_back({"noise 24", noiseVolume({24, 24, 24}, 11), 0.0});
  cases.push_back({"noise 24, iso between levels", noiseVolume({24, 24, 24}, 13, true), 2.5});
  // Integer samples at an integer isovalue: samples equal to iso are outside, vertices can sit on
  // grid points (t = 0), and saddle products tie.
  cases.push_back({"noise 24, iso equal to sample values", noiseVolume({24, 24, 24}, 17, true), 2.0});
  cases.push_back({"noise 24, iso equal to the lowest level", noiseVolume({24, 24, 24}, 19, true), 0.0});
  for (const Case& c : cases) {
    INFO(c.name);
    const TriangleMesh edges = marchingCubesSamples(c.volume, c.iso);
    const TriangleMesh reference = marchingCubesSamplesReference(c.volume, c.iso);
    REQUIRE(!edges.triangles.empty());
    requireSameMesh(edges, reference);
    CHECK(edgeVertexPositions(edges, c.volume) == crossedEdgePoints(c.volume, c.iso));
    const MeshTopology t = topology(edges);
    CHECK(t.misorientedEdges == 0);
    CHECK(t.degenerateTriangles == 0);
  }
}

TEST_CASE("edge-based samples path: noise with many ambiguous cells is closed and matches the reference", "[marching_cubes][edges]") {
  for (uint32_t seed = 1; seed <= 6; ++seed) {
    // Outside border: every surface closes inside the box.
    const Volume v = noiseVolume({20, 18, 17}, seed, seed % 2 == 0, true);
    const double iso = seed % 2 == 0 ? 2.0 : 0.0;
    INFO("seed " << seed);
    REQUIRE(countAmbiguousCells(v, iso) > 100);  // the face decisions are exercised
    const TriangleMesh edges = marchingCubesSamples(v, iso);
    requireSameMesh(edges, marchingCubesSamplesReference(v, iso));
    CHECK(topology(edges).closedAndOriented());
    CHECK(signedVolume(edges) > 0);
  }
}

TEST_CASE("edge-based samples path: rows across 64-sample words, thin and flat grids", "[marching_cubes][edges]") {
  // The inside bits are packed 64 samples to a word: rows of 63, 64, 65 and 129 samples put the
  // last cell and the carries between words at every position; 2 samples on an axis is one layer
  // of cells.
  for (const Dims& dims : {Dims{63, 5, 4}, Dims{64, 4, 5}, Dims{65, 3, 3}, Dims{129, 4, 3}, Dims{2, 9, 7},
                           Dims{9, 2, 7}, Dims{9, 7, 2}, Dims{2, 2, 2}, Dims{66, 2, 2}}) {
    for (uint32_t seed : {3u, 4u}) {
      const Volume v = noiseVolume(dims, seed, seed == 4);
      const double iso = seed == 4 ? 2.0 : 0.0;
      INFO(dims[0] << "x" << dims[1] << "x" << dims[2] << " seed " << seed);
      const TriangleMesh edges = marchingCubesSamples(v, iso);
      requireSameMesh(edges, marchingCubesSamplesReference(v, iso));
      CHECK(edgeVertexPositions(edges, v) == crossedEdgePoints(v, iso));
      CHECK(topology(edges).misorientedEdges == 0);
    }
  }
  SECTION("an axis of one sample has no cells") {
    for (const Dims& dims : {Dims{1, 8, 8}, Dims{8, 1, 8}, Dims{8, 8, 1}}) {
      const Volume v = noiseVolume(dims, 5);
      CHECK(marchingCubesSamples(v, 0.0).triangles.empty());
      CHECK(marchingCubesSamples(v, 0.0).vertices.empty());
    }
  }
}

TEST_CASE("edge-based samples path: empty, full and constant volumes give no mesh", "[marching_cubes][edges]") {
  Volume v;
  v.allocate({70, 9, 8});
  for (float& s : v.samples) s = 3.0f;
  CHECK(marchingCubesSamples(v, 5.0).triangles.empty());   // all outside
  CHECK(marchingCubesSamples(v, 1.0).triangles.empty());   // all inside
  CHECK(marchingCubesSamples(v, 3.0).vertices.empty());    // equal to iso: outside
  v.at(69, 8, 7) = 4.0f;  // one inside sample at the last corner: one corner cut off
  const TriangleMesh corner = marchingCubesSamples(v, 3.0);
  CHECK(corner.triangles.size() == 1);
  CHECK(corner.vertices.size() == 3);
  requireSameMesh(corner, marchingCubesSamplesReference(v, 3.0));
}

TEST_CASE("edge-based samples path: boundary cells, flipped and anisotropic grids", "[marching_cubes][edges]") {
  SECTION("a surface cut by the volume's faces: open only there") {
    const Volume v = sampledVolume(23, [](const Vec3& p) { return 1.25 - length(p - Vec3{0.3, -0.2, 0.1}); });
    const TriangleMesh edges = marchingCubesSamples(v, 0.0);
    requireSameMesh(edges, marchingCubesSamplesReference(v, 0.0));
    std::map<std::pair<uint32_t, uint32_t>, int> directed;
    for (const auto& t : edges.triangles)
      for (int k = 0; k < 3; ++k) ++directed[{t[k], t[(k + 1) % 3]}];
    std::size_t border = 0, inner = 0;
    for (const auto& [e, count] : directed) {
      if (directed.count({e.second, e.first})) continue;
      ++border;
      // Both ends of a border edge lie on a face of the box [-1, 1]^3.
      for (uint32_t id : {e.first, e.second}) {
        const Vec3 p = vertex(edges, id);
        const double toFace = std::min({1 - std::abs(p.x), 1 - std::abs(p.y), 1 - std::abs(p.z)});
        if (toFace > 1e-5) ++inner;
      }
    }
    CHECK(border > 0);
    CHECK(inner == 0);
  }
  SECTION("mirrored and rotated direction cosines, anisotropic spacing") {
    for (const Mat3& direction : {Mat3::diagonal({-1, 1, 1}), Mat3::fromColumns({0, 1, 0}, {1, 0, 0}, {0, 0, -1})}) {
      Volume v = noiseVolume({30, 21, 17}, 23, false, true);
      v.spacing = {0.06, 0.075, 0.09};
      v.direction = direction;
      const TriangleMesh edges = marchingCubesSamples(v, 0.0);
      requireSameMesh(edges, marchingCubesSamplesReference(v, 0.0));
      CHECK(topology(edges).closedAndOriented());
      CHECK(signedVolume(edges) > 0);
    }
  }
}

// ---------------------------------------------------------------------------------------------
// The spline path.

namespace {

std::shared_ptr<Volume> generated(const std::string& kind, int64_t size) {
  GeneratorOptions options;
  options.kind = kind;
  options.size = size;
  return std::make_shared<Volume>(generateVolume(options));
}

// The size^3 samples of `volume` from index `start` on, at the same world positions.
std::shared_ptr<Volume> crop(const Volume& volume, const Dims& start, int64_t size) {
  auto out = std::make_shared<Volume>();
  out->allocate({size, size, size});
  out->spacing = volume.spacing;
  out->direction = volume.direction;
  out->origin = volume.worldFromIndex().point({double(start[0]), double(start[1]), double(start[2])});
  for (int64_t k = 0; k < size; ++k)
    for (int64_t j = 0; j < size; ++j)
      for (int64_t i = 0; i < size; ++i) out->at(i, j, k) = volume.at(start[0] + i, start[1] + j, start[2] + k);
  return out;
}

MeshDesc refined(int refine, bool snap = false) {
  MeshDesc d;
  d.refine = refine;
  d.snap = snap;
  return d;
}

// The largest vertex distance to the implicit surface; `converged` false when more than
// `allowedFailures` of the projections failed (they can leave a cropped grid near its border).
mesh::ImplicitDistance worst(const SplineField& field, double iso, const TriangleMesh& mesh, double* rms = nullptr,
                             double allowedFailures = 0) {
  // Vertices within a voxel of the grid's border may have their foot point outside the grid.
  std::vector<Vec3> points;
  const Affine indexFromWorld = field.worldFromIndex().inverse();
  for (const auto& v : mesh.vertices) {
    const Vec3 q = indexFromWorld.point({v[0], v[1], v[2]});
    bool inner = true;
    for (int a = 0; a < 3; ++a) inner = inner && q[a] > 1 && q[a] < double(field.dims()[a] - 2);
    if (inner) points.push_back({v[0], v[1], v[2]});
  }
  mesh::ImplicitDistance w{0, 0, true};
  double sum2 = 0;
  std::size_t used = 0, failed = 0;
  for (const auto& d : mesh::distancesToImplicit(field, iso, points)) {
    if (!d.converged) {
      ++failed;
      continue;
    }
    w.world = std::max(w.world, d.world);
    w.voxels = std::max(w.voxels, d.voxels);
    sum2 += d.voxels * d.voxels;
    ++used;
  }
  w.converged = double(failed) <= allowedFailures * double(points.size());
  UNSCOPED_INFO("projections failed: " << failed << " of " << points.size());
  if (rms) *rms = std::sqrt(sum2 / double(std::max<std::size_t>(used, 1)));
  return w;
}

}  // namespace

TEST_CASE("spline path: sphere and torus closed and outward; area and volume converge with refine", "[marching_cubes][field]") {
  struct Shape {
    std::string kind;
    double area, volume;
    double minRadius;  // the smallest principal radius of curvature
  };
  // The torus's principal radii are r and (R + r cos v) / cos v, whose magnitude is >= R - r > r.
  const double R = 0.55, r = 0.25, s = 0.6;
  for (const Shape& shape : {Shape{"sphere", 4 * kPi * s * s, 4.0 / 3.0 * kPi * s * s * s, s},
                             Shape{"torus", 4 * kPi * kPi * R * r, 2 * kPi * kPi * R * r * r, r}}) {
    const SplineField field(generated(shape.kind, 24), Reconstruction::BSplineInterp);
    double previousArea = 1e9, previousVolume = 1e9;
    for (int refine : {1, 2, 4}) {
      const TriangleMesh mesh = marchingCubesField(field, 0.0, refined(refine));
      INFO(shape.kind << " refine " << refine);
      CHECK(topology(mesh).closedAndOriented());
      const double areaError = std::abs(area(mesh) / shape.area - 1);
      const double volumeError = std::abs(signedVolume(mesh) / shape.volume - 1);
      // Chord error: an edge of length l on a surface of smallest curvature radius rho stays
      // within the sagitta d = l^2 / (8 rho) of it; marching-cubes edges are at most a cell
      // diagonal, l <= sqrt(3) h, so d <= 3 h^2 / (8 rho). An offset d changes the area by a
      // relative d (k1 + k2) <= 2 d / rho and the volume by A d / V <= 3 d / rho (sphere
      // A / V = 3 / rho, torus 2 / r): at most 9/8 (h / rho)^2. The bound 2 (h / rho)^2 leaves
      // room for the vertices' linear interpolation along the edges, an error of the same order.
      const double h = 2.0 / 23.0 / refine;
      const double rho = shape.minRadius;
      CHECK(areaError < 2 * h * h / (rho * rho));
      CHECK(volumeError < 2 * h * h / (rho * rho));
      CHECK(areaError < previousArea);
      CHECK(volumeError < previousVolume);
      previousArea = areaError;
      previousVolume = volumeError;
    }
  }
}

TEST_CASE("spline path: snapped vertices lie on the spline surface, normals are outward", "[marching_cubes][field]") {
  const SplineField field(generated("torus", 20), Reconstruction::BSplineInterp);
  const TriangleMesh snapped = marchingCubesField(field, 0.0, refined(2, true));
  CHECK(topology(snapped).closedAndOriented());
  const mesh::ImplicitDistance d = worst(field, 0.0, snapped);
  CHECK(d.converged);
  CHECK(d.voxels < 1e-6);
  const TriangleMesh linear = marchingCubesField(field, 0.0, refined(2, false));
  CHECK(worst(field, 0.0, linear).voxels > 1e-4);  // linear interpolation is visibly off
  // Outward normals: towards decreasing field values (the analytic gradient, negated).
  std::size_t inward = 0;
  for (std::size_t i = 0; i < snapped.vertices.size(); ++i) {
    const Vec3 p = vertex(snapped, uint32_t(i));
    const Vec3 n{snapped.normals[i][0], snapped.normals[i][1], snapped.normals[i][2]};
    const Vec3 q = field.worldFromIndex().inverse().point(p + n * 0.01);
    if (!(field.value(q) < 0)) ++inward;
  }
  CHECK(inward == 0);
}

TEST_CASE("spline path: mesh-to-implicit distance falls ~4x per doubling of refine", "[marching_cubes][field]") {
  // Marschner-Lobb 64^3, cropped to 20^3 samples around the surface's wavy part to stay fast.
  const SplineField field(crop(*generated("marschner-lobb", 64), {30, 30, 22}, 20), Reconstruction::BSplineInterp);
  double previous = 0;
  for (int refine : {1, 2, 4}) {
    double rms = 0;
    const mesh::ImplicitDistance w = worst(field, 0.5, marchingCubesField(field, 0.5, refined(refine)), &rms, 0.01);
    CHECK(w.converged);
    UNSCOPED_INFO("refine " << refine << " rms " << rms << " voxels");
    if (previous > 0) {
      CHECK(previous / rms > 2.8);
      CHECK(previous / rms < 5.5);
    }
    previous = rms;
  }
}

TEST_CASE("spline path: convergence on a crop of a real CT head", "[marching_cubes][field][data]") {
  const std::string path = std::string(ISOSPLINE_SHARED_DATA) + "/vtk-headsq-quarter/quarter.nhdr";
  if (!std::filesystem::exists(path)) {
    WARN("shared data absent: " << path);
    return;
  }
  const Volume head = loadVolume(path);
  // 32^3 samples through the skull at the bone isovalue 1150 (CATALOG.md).
  const SplineField field(crop(head, {16, 0, 40}, 32), Reconstruction::BSplineInterp);
  double previous = 0;
  for (int refine : {1, 2, 4}) {
    double rms = 0;
    const TriangleMesh mesh = marchingCubesField(field, 1150, refined(refine));
    REQUIRE(!mesh.triangles.empty());
    CHECK(topology(mesh).misorientedEdges == 0);
    CHECK(worst(field, 1150, mesh, &rms, 0.01).converged);
    UNSCOPED_INFO("refine " << refine << " rms " << rms << " voxels");
    if (previous > 0) CHECK(previous / rms > 2.5);
    previous = rms;
  }
}

TEST_CASE("spline path: flipped grid stays outward, result independent of threads", "[marching_cubes][field]") {
  auto v = std::make_shared<Volume>();
  v->allocate({20, 20, 20});
  v->spacing = {0.1, 0.1, 0.1};
  v->direction = Mat3::diagonal({1, -1, 1});
  v->origin = {-0.95, 0.95, -0.95};
  sampleInto(*v, SphereField(0.6));
  const SplineField field(v, Reconstruction::BSplineInterp);
  TriangleMesh one, two;
  tbb::task_arena(1).execute([&] { one = marchingCubesField(field, 0.0, refined(2)); });
  tbb::task_arena(2).execute([&] { two = marchingCubesField(field, 0.0, refined(2)); });
  CHECK(one.vertices == two.vertices);
  CHECK(one.triangles == two.triangles);
  CHECK(topology(one).closedAndOriented());
  CHECK(signedVolume(one) == Approx(4.0 / 3.0 * kPi * 0.216).epsilon(0.01));
}

namespace {

// The spline's values at the grid points, as a volume of the same geometry: the samples path on
// it is a brute-force reference for the spline path at refine 1.
Volume gridValues(const SplineField& field) {
  Volume v;
  v.allocate(field.dims());
  v.spacing = field.volume().spacing;
  v.origin = field.volume().origin;
  v.direction = field.volume().direction;
  const Dims& n = field.dims();
  for (int64_t k = 0; k < n[2]; ++k)
    for (int64_t j = 0; j < n[1]; ++j)
      for (int64_t i = 0; i < n[0]; ++i) v.at(i, j, k) = float(field.value({double(i), double(j), double(k)}));
  return v;
}

// Smooth ripples along x (a zero about every 11.5 samples), tilted a little in y and z: the
// macrocells near the zeros are candidates, those at the crests are not.
Volume rippleVolume(const Dims& dims) {
  Volume v;
  v.allocate(dims);
  for (int64_t k = 0; k < dims[2]; ++k)
    for (int64_t j = 0; j < dims[1]; ++j)
      for (int64_t i = 0; i < dims[0]; ++i)
        v.at(i, j, k) =
            float(0.9 * std::cos(2 * kPi * double(i) / 23.0) + 0.02 * double(j) - 0.01 * double(k));
  return v;
}

// Each vertex of a refine-1 mesh (index space) by the grid edge it lies on: its grid point below
// and the axis of its one fractional coordinate (none for a vertex on a grid point). Sorting by
// position instead pairs the wrong vertices where two edges' crossings tie in the leading
// coordinate to within rounding (the ripples' tilt makes many such ties).
std::map<std::array<int64_t, 4>, Position> verticesByEdge(const TriangleMesh& mesh, const Affine& indexFromWorld) {
  std::map<std::array<int64_t, 4>, Position> out;
  for (const Position& v : mesh.vertices) {
    const Vec3 p = indexFromWorld.point(Vec3{v[0], v[1], v[2]});
    std::array<int64_t, 4> key{0, 0, 0, -1};
    for (int a = 0; a < 3; ++a) {
      const double nearest = std::round(p[a]);
      if (std::abs(p[a] - nearest) < 1e-4) {
        key[std::size_t(a)] = int64_t(nearest);
      } else {
        key[std::size_t(a)] = int64_t(std::floor(p[a]));
        key[3] = a;
      }
    }
    out.emplace(key, v);
  }
  return out;
}

}  // namespace

TEST_CASE("spline path at refine 1: the samples path's mesh of the spline's grid values", "[marching_cubes][field][edges]") {
  std::vector<std::pair<std::string, std::shared_ptr<Volume>>> volumes;
  volumes.emplace_back("sphere 23", generated("sphere", 23));
  volumes.emplace_back("marschner-lobb 30", generated("marschner-lobb", 30));
  // Noise: many ambiguous faces; dims not multiples of the 4-cell macrocells, 2 samples thick.
  volumes.emplace_back("noise 21x18x13", std::make_shared<Volume>(noiseVolume({21, 18, 13}, 29)));
  volumes.emplace_back("noise 66x9x2", std::make_shared<Volume>(noiseVolume({66, 9, 2}, 31)));
  // 65 samples: the last macrocell column ends on point 64, the first of a second 64-bit word.
  volumes.emplace_back("noise 65x6x5", std::make_shared<Volume>(noiseVolume({65, 6, 5}, 43)));
  volumes.emplace_back("noise 129x5x9", std::make_shared<Volume>(noiseVolume({129, 5, 9}, 47)));
  volumes.emplace_back("noise 2x7x9", std::make_shared<Volume>(noiseVolume({2, 7, 9}, 37)));
  // 300 wide: 75 macrocell columns, so runs of candidate columns and gaps cross the two 64-bit
  // words of a row's column mask; 40 planes: more than two kClassifyChunk grains, so the streaming
  // sums run in several chunks of planes (each recomputing its boundary planes).
  volumes.emplace_back("ripples 300x7x40", std::make_shared<Volume>(rippleVolume({300, 7, 40})));
  for (const auto& [name, volume] : volumes) {
    const double iso = name.rfind("marschner", 0) == 0 ? 0.5 : 0.0;
    INFO(name);
    SECTION(name + ", trilinear: the grid values are the samples, so the same triangles exactly") {
      const SplineField field(volume, Reconstruction::Trilinear);
      const TriangleMesh spline = marchingCubesField(field, iso, refined(1));
      const TriangleMesh samples = marchingCubesSamples(*volume, iso);
      REQUIRE(!spline.triangles.empty());
      CHECK(canonicalTriangles(spline) == canonicalTriangles(samples));
      CHECK(topology(spline).misorientedEdges == 0);
    }
    // The three cubic variants: the interpolation spline, the approximation spline, and the
    // interpolation spline with the periodic boundary (the padding the grid values read differs).
    for (const auto& [label, reconstruction, boundary] :
         {std::tuple{"interpolation", Reconstruction::BSplineInterp, Boundary::Mirror},
          std::tuple{"approximation", Reconstruction::BSplineApprox, Boundary::Mirror},
          std::tuple{"periodic interpolation", Reconstruction::BSplineInterp, Boundary::Periodic}})
    SECTION(name + ", " + label + " spline: same triangles to rounding, normals the analytic gradient") {
      const SplineField field(volume, reconstruction, boundary);
      const TriangleMesh spline = marchingCubesField(field, iso, refined(1));
      const TriangleMesh samples = marchingCubesSamples(gridValues(field), iso);
      REQUIRE(!spline.triangles.empty());
      REQUIRE(spline.triangles.size() == samples.triangles.size());
      REQUIRE(spline.vertices.size() == samples.vertices.size());
      // The same vertex on every crossed edge, to rounding.
      const auto a = verticesByEdge(spline, field.indexFromWorld()), b = verticesByEdge(samples, field.indexFromWorld());
      REQUIRE(a.size() == b.size());
      double worst = 0;
      for (const auto& [edge, position] : a) {
        const auto match = b.find(edge);
        REQUIRE(match != b.end());
        for (int c = 0; c < 3; ++c) worst = std::max(worst, double(std::abs(position[c] - match->second[c])));
      }
      CHECK(worst < 1e-5);
      CHECK(topology(spline).misorientedEdges == 0);
      CHECK(topology(spline).degenerateTriangles == 0);
      const Affine indexFromWorld = field.worldFromIndex().inverse();
      double worstNormal = 0;
      for (std::size_t i = 0; i < spline.vertices.size(); ++i) {
        const Vec3 q = indexFromWorld.point(vertex(spline, uint32_t(i)));
        const Vec3 expected = normalize(field.worldGradientFromIndexGradient() * -field.sample(q).gradient);
        const Vec3 got{spline.normals[i][0], spline.normals[i][1], spline.normals[i][2]};
        worstNormal = std::max(worstNormal, length(got - expected));
      }
      CHECK(worstNormal < 1e-4);
    }
  }
}

TEST_CASE("spline path at refine 1: closed on noise, empty off the value range, independent of threads", "[marching_cubes][field][edges]") {
  const auto v = std::make_shared<Volume>(noiseVolume({19, 23, 17}, 41, false, true));
  const SplineField field(v, Reconstruction::BSplineInterp);
  TriangleMesh one, two;
  tbb::task_arena(1).execute([&] { one = marchingCubesField(field, 0.0, refined(1)); });
  tbb::task_arena(2).execute([&] { two = marchingCubesField(field, 0.0, refined(1)); });
  REQUIRE(!one.triangles.empty());
  CHECK(one.vertices == two.vertices);
  CHECK(one.triangles == two.triangles);
  CHECK(topology(one).closedAndOriented());
  CHECK(signedVolume(one) > 0);
  CHECK(marchingCubesField(field, 100.0, refined(1)).triangles.empty());
  CHECK(marchingCubesField(field, -100.0, refined(1)).triangles.empty());
}

TEST_CASE("spline path: bad options", "[marching_cubes][field]") {
  const SplineField field(generated("sphere", 8), Reconstruction::BSplineInterp);
  CHECK_THROWS_AS(marchingCubesField(field, 0.0, refined(0)), Error);
  CHECK_THROWS_AS(marchingCubesField(field, NAN, refined(1)), Error);
  CHECK(marchingCubesField(field, 10.0, refined(2)).triangles.empty());
}

}  // namespace isospline::test
