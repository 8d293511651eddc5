// The one TU of the mesh checks that includes CGAL's Surface_mesh and Polygon_mesh_processing.
#include "isospline/mesh/cgal/cgal_mesh.h"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/connected_components.h>
#include <CGAL/Polygon_mesh_processing/measure.h>
#include <CGAL/Polygon_mesh_processing/orientation.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/boost/graph/IO/polygon_mesh_io.h>
#include <CGAL/boost/graph/helpers.h>

#include <algorithm>
#include <cctype>
#include <filesystem>

#include "isospline/core/atomic_file.h"
#include "isospline/core/error.h"
#include "surface_mesh.h"

namespace isospline::mesh {

namespace PMP = CGAL::Polygon_mesh_processing;

CgalMesh toSurfaceMesh(const TriangleMesh& mesh, std::size_t* rejected) {
  CgalMesh sm;
  sm.reserve(CgalMesh::size_type(mesh.vertices.size()), CgalMesh::size_type(3 * mesh.triangles.size() / 2),
             CgalMesh::size_type(mesh.triangles.size()));
  std::vector<CgalMesh::Vertex_index> ids;
  ids.reserve(mesh.vertices.size());
  for (const auto& v : mesh.vertices) ids.push_back(sm.add_vertex(CgalPoint(v[0], v[1], v[2])));
  std::size_t refused = 0;
  for (const auto& t : mesh.triangles) {
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2] || sm.add_face(ids[t[0]], ids[t[1]], ids[t[2]]) == CgalMesh::null_face())
      ++refused;
  }
  if (rejected) *rejected = refused;
  return sm;
}

MeshCheck checkMesh(const TriangleMesh& mesh, bool checkSelfIntersection) {
  MeshCheck check;
  check.vertices = mesh.vertices.size();
  check.triangles = mesh.triangles.size();
  CgalMesh sm = toSurfaceMesh(mesh, &check.rejectedTriangles);
  check.valid = CGAL::is_valid_polygon_mesh(sm) && check.rejectedTriangles == 0;
  for (auto h : sm.halfedges())
    if (sm.is_border(h)) ++check.borderEdges;
  check.closed = CGAL::is_closed(sm);
  if (sm.number_of_faces() > 0) {
    auto componentMap = sm.add_property_map<CgalMesh::Face_index, std::size_t>("f:component", 0).first;
    check.components = PMP::connected_components(sm, componentMap);
  }
  check.area = CGAL::to_double(PMP::area(sm));
  if (check.closed && sm.number_of_faces() > 0) {
    check.volume = CGAL::to_double(PMP::volume(sm));
    // is_outward_oriented looks at one extreme vertex per component; the signed volume is
    // reported alongside as the global witness.
    check.outward = PMP::is_outward_oriented(sm) && *check.volume > 0;
  }
  if (checkSelfIntersection)
    check.selfIntersecting = PMP::does_self_intersect<CGAL::Sequential_tag>(sm);
  return check;
}

std::string checkMeshPath(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  if (ext != ".ply" && ext != ".obj" && ext != ".off" && ext != ".stl")
    throw Error(path, "unknown mesh format '" + ext + "' (use .ply, .obj, .off or .stl)");
  return ext;
}

void writeMesh(const TriangleMesh& mesh, const std::string& path) {
  const std::string ext = checkMeshPath(path);
  std::size_t rejected = 0;
  const CgalMesh sm = toSurfaceMesh(mesh, &rejected);
  if (rejected > 0)
    warn(path + ": " + std::to_string(rejected) + " non-manifold triangles left out of the file");
  // Through a temporary file renamed over `path` when complete (core/atomic_file.h): a full disk
  // is an error and never leaves a partial mesh.
  writeFileAtomically(path, [&](std::ostream& out) {
    bool ok = false;
    if (ext == ".ply") ok = CGAL::IO::write_PLY(out, sm, CGAL::parameters::use_binary_mode(true));
    else if (ext == ".stl") ok = CGAL::IO::write_STL(out, sm, CGAL::parameters::use_binary_mode(true));
    else if (ext == ".obj") ok = CGAL::IO::write_OBJ(out, sm, CGAL::parameters::stream_precision(9));
    else ok = CGAL::IO::write_OFF(out, sm, CGAL::parameters::stream_precision(9));
    if (!ok) throw Error(path, "could not write the mesh");
  });
}

}  // namespace isospline::mesh
