// Marching-cubes meshes against the implicit surface the ray tracer hits (docs/meshes.md,
// "compare"): the first surface of a scene meshed at each refinement, measured in object space
// (mesh vertices to the implicit surface, implicit hit points to the mesh, Hausdorff distance to
// a snapped reference mesh) and in image space (the same renderer and camera draw the mesh:
// depth, normal and coverage differences per pixel). The library behind `isospline compare` and
// Python's `isospline.compare`; a library of its own (isospline_compare) because it links CGAL.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "isospline/scene/scene_desc.h"
#include "isospline/volume/volume.h"

namespace isospline {

struct MeshComparisonOptions {
  std::vector<int> refinements{1, 2, 4, 8};  // each 1..kMaxMeshRefine
  std::string imagesFolder;  // set: per-pixel heat maps refine<R>_{depth,normal,mismatch}.png there
  std::string name;          // names the scene in errors and warnings ("" : "scene")
};

// The report: {"iso", "implicit_hits", "voxel" (world units of one voxel, the mean spacing),
// "refinements": [{refine, triangles, vertices, extraction_seconds, mesh_to_implicit,
// implicit_to_mesh, hausdorff, image_depth, image_normal_deg, image_mismatch_fraction}, ...]}, with
// distances in world units and in voxels. `volume` (when set) replaces the scene's volume.
// Throws Error for bad refinements, a scene without surfaces or an empty mesh.
nlohmann::json compareMeshes(const SceneDesc& scene, std::shared_ptr<const Volume> volume,
                             const MeshComparisonOptions& options);

}  // namespace isospline
