// TEMPORARY test-only stand-ins for loadVolume (issue 3) and marchingCubesField (issue 7) so the
// renderer links before they land. Delete each when its source arrives from main.
#include "isospline/error.h"
#include "isospline/marching_cubes.h"
#include "isospline/volume_io.h"

namespace isospline {

Volume loadVolume(const std::string& path, const LoadOptions&) { throw Error(path, "volume reader not merged yet"); }

TriangleMesh marchingCubesField(const SplineField&, double, const MeshDesc&) { return {}; }

}  // namespace isospline
