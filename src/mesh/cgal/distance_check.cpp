// AABB-tree point-to-mesh distances and CGAL's approximate Hausdorff distance: the second (and
// last) CGAL translation unit of the mesh path.
#include "isospline/mesh/cgal/distance_check.h"

#include <CGAL/AABB_face_graph_triangle_primitive.h>
#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/Polygon_mesh_processing/distance.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

#include "isospline/core/error.h"
#include "surface_mesh.h"

namespace isospline::mesh {

namespace PMP = CGAL::Polygon_mesh_processing;

DistanceStats summarize(std::vector<double> values) {
  values.erase(std::remove_if(values.begin(), values.end(), [](double v) { return !std::isfinite(v); }), values.end());
  DistanceStats s;
  s.count = values.size();
  if (values.empty()) return s;
  double sum = 0, sum2 = 0;
  for (double v : values) {
    sum += v;
    sum2 += v * v;
  }
  s.mean = sum / double(values.size());
  s.rms = std::sqrt(sum2 / double(values.size()));
  // p95: the nearest-rank percentile (the smallest value with at least 95% at or below it).
  const std::size_t rank = std::size_t(std::ceil(0.95 * double(values.size()))) - 1;
  std::nth_element(values.begin(), values.begin() + long(rank), values.end());
  s.p95 = values[rank];
  s.max = *std::max_element(values.begin(), values.end());
  return s;
}

struct PointToMeshDistance::Impl {
  using Primitive = CGAL::AABB_face_graph_triangle_primitive<CgalMesh>;
  using Tree = CGAL::AABB_tree<CGAL::AABB_traits<CgalKernel, Primitive>>;
  CgalMesh mesh;
  std::unique_ptr<Tree> tree;
};

PointToMeshDistance::PointToMeshDistance(const TriangleMesh& mesh) : impl_(std::make_unique<Impl>()) {
  std::size_t rejected = 0;
  impl_->mesh = toSurfaceMesh(mesh, &rejected);
  if (impl_->mesh.number_of_faces() == 0) throw Error("mesh", "no triangles to measure distances to");
  impl_->tree = std::make_unique<Impl::Tree>(faces(impl_->mesh).first, faces(impl_->mesh).second, impl_->mesh);
  impl_->tree->accelerate_distance_queries();
}

PointToMeshDistance::~PointToMeshDistance() = default;

double PointToMeshDistance::distance(const Vec3& p) const {
  return std::sqrt(CGAL::to_double(impl_->tree->squared_distance(CgalPoint(p.x, p.y, p.z))));
}

std::vector<double> PointToMeshDistance::distances(const std::vector<Vec3>& points) const {
  std::vector<double> out(points.size());
  tbb::parallel_for(std::size_t(0), points.size(), [&](std::size_t i) { out[i] = distance(points[i]); });
  return out;
}

double approximateHausdorff(const TriangleMesh& a, const TriangleMesh& b, double errorBound) {
  std::size_t rejected = 0;
  const CgalMesh ma = toSurfaceMesh(a, &rejected), mb = toSurfaceMesh(b, &rejected);
  if (ma.number_of_faces() == 0 || mb.number_of_faces() == 0) throw Error("mesh", "Hausdorff distance of an empty mesh");
  if (!(errorBound > 0)) throw Error("hausdorff", "the sampling spacing must be positive");
  // Grid sampling of both meshes' faces at `errorBound` spacing: the estimate is within about
  // that much of the true value (it can only be an underestimate).
  const auto sampling = CGAL::parameters::use_grid_sampling(true).grid_spacing(errorBound);
  return CGAL::to_double(PMP::approximate_symmetric_Hausdorff_distance<CGAL::Sequential_tag>(ma, mb, sampling, sampling));
}

}  // namespace isospline::mesh
