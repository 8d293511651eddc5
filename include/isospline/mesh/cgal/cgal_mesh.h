// What CGAL says about a marching-cubes mesh, and writing it to a file. The interface holds no
// CGAL types: only src/mesh/cgal/ compiles against CGAL (a CGAL TU is expensive).
#pragma once

#include <cstddef>
#include <optional>
#include <string>

#include "isospline/mesh/triangle_mesh.h"

namespace isospline::mesh {

struct MeshCheck {
  std::size_t vertices = 0, triangles = 0;
  // Triangles CGAL's Surface_mesh refused (a non-manifold edge or vertex, or a repeated vertex).
  std::size_t rejectedTriangles = 0;
  bool valid = false;        // CGAL::is_valid_polygon_mesh, and no triangle rejected
  bool closed = false;       // CGAL::is_closed: no border edge
  std::size_t borderEdges = 0;
  std::size_t components = 0;  // connected components
  // Outward orientation: CGAL::Polygon_mesh_processing::is_outward_oriented on closed meshes
  // (std::nullopt for open ones, where "outward" is undefined).
  std::optional<bool> outward;
  std::optional<bool> selfIntersecting;  // only when asked for (it is the slow check)
  double area = 0;                       // PMP::area
  std::optional<double> volume;          // PMP::volume, closed meshes only (signed by winding)
};

MeshCheck checkMesh(const TriangleMesh& mesh, bool checkSelfIntersection = false);

// The lower-case extension of `path` when writeMesh can write it (".ply", ".obj", ".off", ".stl");
// throws Error(path, ...) otherwise. Commands call it to fail before the extraction.
std::string checkMeshPath(const std::string& path);

// Writes through CGAL::IO::write_polygon_mesh; the format follows the extension (.ply binary,
// .obj, .off, .stl binary). Throws Error(path, ...) for an unknown extension or a failed write.
void writeMesh(const TriangleMesh& mesh, const std::string& path);

}  // namespace isospline::mesh
