// TEMPORARY test-only stand-in for marchingCubesField (issue 7) so the renderer links before the
// mesh path lands. Delete this file when src/marching_cubes.cpp arrives from main.
#include "isospline/marching_cubes.h"

namespace isospline {

TriangleMesh marchingCubesField(const SplineField&, double, const MeshDesc&) { return {}; }

}  // namespace isospline
