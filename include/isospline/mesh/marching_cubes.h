// Marching cubes (ours: Debian's CGAL 5.5 has none) giving watertight, consistently oriented meshes
// in world space, either from the raw samples or from the spline field resampled `refine` times
// per voxel edge. No CGAL here: the renderer draws these meshes through Embree.
#pragma once

#include "isospline/field/cell_bounds.h"
#include "isospline/field/spline_field.h"
#include "isospline/mesh/mesh_options.h"
#include "isospline/mesh/triangle_mesh.h"
#include "isospline/volume/volume.h"

namespace isospline {

// The classic trilinear mesh of the samples: edge-based passes over rows (in the manner of
// Flying Edges, Schroeder, Maynard & Geveci 2015), written straight into the output arrays.
TriangleMesh marchingCubesSamples(const Volume& volume, double iso);
// The same mesh (same triangles on the same vertex positions, numbered in another order) by the
// plane-by-plane slab sweep that the samples path used before: the oracle its tests compare to.
TriangleMesh marchingCubesSamplesReference(const Volume& volume, double iso);

// The spline field resampled at `options.refine` samples per voxel edge, slab by slab and only in
// the cells active for `iso` by `bounds` (built from `field`: the renderer's active-cell test);
// vertices snapped to the spline surface with `options.snap`; normals from the analytic gradient.
// At refine 1 without snap: the edge-based extractor of the samples path on the spline's values at
// the grid points, evaluated only in the macrocells whose coefficient range holds `iso`.
TriangleMesh marchingCubesField(const SplineField& field, const CellBounds& bounds, double iso,
                                const MeshOptions& options);
// The same for a caller without bounds: builds them first (4 bytes per cell).
TriangleMesh marchingCubesField(const SplineField& field, double iso, const MeshOptions& options);

}  // namespace isospline
