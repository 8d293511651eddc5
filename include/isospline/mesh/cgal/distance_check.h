// Distances between a mesh and other geometry, through CGAL (AABB tree, approximate Hausdorff).
// The interface holds no CGAL types (only src/mesh/cgal/ includes CGAL). The
// distances of mesh vertices to the implicit surface need only the spline field:
// mesh/implicit_distance.h (core).
#pragma once

#include <cstddef>
#include <memory>
#include <vector>

#include "isospline/core/math.h"
#include "isospline/mesh/triangle_mesh.h"

namespace isospline::mesh {

struct DistanceStats {
  std::size_t count = 0;
  double mean = 0, rms = 0, p95 = 0, max = 0;
};

// Summary of non-negative values (NaN entries are dropped); all zero when empty.
DistanceStats summarize(std::vector<double> values);

// Euclidean distance from points to the nearest point of a triangle mesh (CGAL AABB_tree with
// accelerated distance queries); thread-safe queries, evaluated in parallel.
class PointToMeshDistance {
 public:
  explicit PointToMeshDistance(const TriangleMesh& mesh);
  ~PointToMeshDistance();
  PointToMeshDistance(const PointToMeshDistance&) = delete;
  PointToMeshDistance& operator=(const PointToMeshDistance&) = delete;

  double distance(const Vec3& point) const;
  std::vector<double> distances(const std::vector<Vec3>& points) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// CGAL's approximate symmetric Hausdorff distance between two meshes
// (PMP::approximate_symmetric_Hausdorff_distance, sequential tag), sampling both meshes' faces
// on a grid of spacing `errorBound` (world units).
double approximateHausdorff(const TriangleMesh& a, const TriangleMesh& b, double errorBound);

}  // namespace isospline::mesh
