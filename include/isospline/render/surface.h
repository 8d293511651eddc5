// Second phase of a hit (the first is trace/hit.h): from the accepted preliminary hit, the world
// point, the normal by the chosen estimator and the offset epsilon for secondary rays.
#pragma once

#include <array>

#include <limits>

#include "isospline/core/ray.h"
#include "isospline/field/patch_cache.h"
#include "isospline/field/spline_field.h"
#include "isospline/mesh/triangle_mesh.h"

namespace isospline {

// The accepted hit, ready for shading.
struct SurfaceHit {
  double t = std::numeric_limits<double>::infinity();
  Vec3 position;       // world
  Vec3 normal;         // world, unit, outward (towards decreasing values) then turned to face the ray
  double epsilon = 0;  // offset for secondary rays leaving this point (world units)
  int surface = -1;    // index into the scene's surfaces
  std::array<int32_t, 3> cell{-1, -1, -1};  // the hit cell (implicit surfaces), -1 for meshes
};

// Scale of the offset for secondary rays: a fraction of the smallest voxel edge (world), plus a
// relative term for the float precision Embree traverses in.
double secondaryRayEpsilon(const SplineField& field, const Vec3& worldPoint, double t);

// An implicit-surface hit at distance t along `ray` (world). The normal is the estimator's
// gradient taken to world space by the inverse transpose of worldFromIndex, negated so it points
// towards decreasing values (outward), normalised, then flipped to face the incoming ray
// (two-sided shading). A vanishing gradient falls back to -direction.
// The analytic gradient is the derivative of the hit cell's Bezier patch (field/bezier_patch.h),
// the patch the root was found on, looked up in `patches` (the thread's cache, where the tracer
// just left it) or converted when null; a cell that does not hold the point (beyond a rounding
// slack) is not trusted, and the field's own gradient is taken there instead. `analyticGradient`
// (analytic normals only): that derivative as the tracer computed it at the root (index space,
// TraceHit::gradient), taken as it is.
SurfaceHit implicitSurfaceHit(const SplineField& field, NormalMode mode, const Ray& ray, double t, int surface,
                              const std::array<int64_t, 3>& cell, PatchCache* patches = nullptr,
                              const Vec3* analyticGradient = nullptr);

// A triangle-mesh hit: barycentric interpolation of the vertex normals (smooth) or the face normal.
SurfaceHit meshSurfaceHit(const TriangleMesh& mesh, bool smoothNormals, const SplineField& field, const Ray& ray,
                          double t, unsigned triangle, float u, float v, int surface);

}  // namespace isospline
