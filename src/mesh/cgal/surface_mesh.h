// Private to src/mesh: the CGAL types the mesh TUs share.
#pragma once

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Surface_mesh.h>

#include "isospline/mesh/triangle_mesh.h"

namespace isospline::mesh {

using CgalKernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using CgalPoint = CgalKernel::Point_3;
using CgalMesh = CGAL::Surface_mesh<CgalPoint>;

// Faces that would make the mesh non-manifold are refused and counted in *rejected.
CgalMesh toSurfaceMesh(const TriangleMesh& mesh, std::size_t* rejected);

}  // namespace isospline::mesh
