// An indexed triangle mesh in world space: what marching cubes produces (mesh/marching_cubes.h),
// what CGAL checks and writes (mesh/cgal/cgal_mesh.h), and what the renderer draws as Embree triangles.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "isospline/core/math.h"

namespace isospline {

struct TriangleMesh {
  std::vector<std::array<float, 3>> vertices;  // world space
  std::vector<std::array<float, 3>> normals;   // per vertex, unit, outward (towards lower values)
  std::vector<std::array<uint32_t, 3>> triangles;  // counter-clockwise seen from outside
};

}  // namespace isospline
