// Mesh facts computed directly from the indexed triangles (no CGAL), for the marching-cubes tests:
// edge pairing (closed and consistently oriented), area, and enclosed volume by the divergence
// theorem V = 1/6 sum p0 . (p1 x p2) (positive when the triangles wind outward).
#pragma once

#include <cmath>
#include <functional>
#include <map>
#include <utility>

#include "isospline/core/math.h"
#include "isospline/mesh/triangle_mesh.h"
#include "isospline/volume/volume.h"

namespace isospline::test {

struct MeshTopology {
  std::size_t boundaryEdges = 0;      // directed edges without their opposite
  std::size_t misorientedEdges = 0;   // directed edges used twice (neighbours disagree)
  std::size_t degenerateTriangles = 0;  // repeated vertex ids
  bool closedAndOriented() const { return boundaryEdges == 0 && misorientedEdges == 0 && degenerateTriangles == 0; }
};

inline MeshTopology topology(const TriangleMesh& mesh) {
  std::map<std::pair<uint32_t, uint32_t>, int> directed;
  MeshTopology t;
  for (const auto& tri : mesh.triangles) {
    if (tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2]) ++t.degenerateTriangles;
    for (int k = 0; k < 3; ++k) ++directed[{tri[k], tri[(k + 1) % 3]}];
  }
  for (const auto& [edge, count] : directed) {
    if (count > 1) t.misorientedEdges += std::size_t(count - 1);
    if (!directed.count({edge.second, edge.first})) ++t.boundaryEdges;
  }
  return t;
}

inline Vec3 vertex(const TriangleMesh& mesh, uint32_t i) {
  return {mesh.vertices[i][0], mesh.vertices[i][1], mesh.vertices[i][2]};
}

inline double area(const TriangleMesh& mesh) {
  double a = 0;
  for (const auto& tri : mesh.triangles) {
    const Vec3 p0 = vertex(mesh, tri[0]), p1 = vertex(mesh, tri[1]), p2 = vertex(mesh, tri[2]);
    a += 0.5 * length(cross(p1 - p0, p2 - p0));
  }
  return a;
}

inline double signedVolume(const TriangleMesh& mesh) {
  double v = 0;
  for (const auto& tri : mesh.triangles)
    v += dot(vertex(mesh, tri[0]), cross(vertex(mesh, tri[1]), vertex(mesh, tri[2])));
  return v / 6;
}

// A volume of n^3 samples on [-1,1]^3 (origin -1, spacing 2/(n-1)) holding f(world point).
inline Volume sampledVolume(int64_t n, const std::function<double(const Vec3&)>& f) {
  Volume v;
  v.allocate({n, n, n});
  const double h = 2.0 / double(n - 1);
  v.spacing = {h, h, h};
  v.origin = {-1, -1, -1};
  for (int64_t k = 0; k < n; ++k)
    for (int64_t j = 0; j < n; ++j)
      for (int64_t i = 0; i < n; ++i) v.at(i, j, k) = float(f(v.worldFromIndex().point({double(i), double(j), double(k)})));
  return v;
}

constexpr double kPi = 3.14159265358979323846;

}  // namespace isospline::test
