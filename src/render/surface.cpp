#include "isospline/render/surface.h"

#include "isospline/field/bezier_patch.h"

#include <algorithm>
#include <cmath>

namespace isospline {

namespace {
// Outward (already world, maybe unnormalised) -> unit, facing the ray.
Vec3 faceRay(Vec3 n, const Vec3& direction) {
  n = normalize(n);
  if (!(dot(n, n) > 0) || !isFinite(n)) return -direction;
  return dot(n, direction) > 0 ? -n : n;
}
}  // namespace

double secondaryRayEpsilon(const SplineField& field, const Vec3& worldPoint, double t) {
  const Mat3& m = field.worldFromIndex().linear;
  double minEdge = std::numeric_limits<double>::infinity();
  for (int axis = 0; axis < 3; ++axis) minEdge = std::min(minEdge, length(m.column(axis)));
  // 1e-3 voxel is 100x the root tolerance (1e-5 voxel), so a secondary ray cannot re-find the
  // root it leaves; the relative term covers float rounding of origin and t inside Embree.
  const double scale = std::max({std::abs(worldPoint.x), std::abs(worldPoint.y), std::abs(worldPoint.z), t});
  return std::max(1e-3 * minEdge, 1e-6 * scale);
}

namespace {
// The hit's point in index space. It can land a rounding error outside the grid at its faces;
// the gradient is defined up to the boundary, so clamp into [0, n-1].
Vec3 clampedIndexPoint(const SplineField& field, const Vec3& world) {
  Vec3 p = field.indexFromWorld().point(world);
  for (int a = 0; a < 3; ++a) p[a] = std::clamp(p[a], 0.0, double(field.dims()[a] - 1));
  return p;
}

// The index-space gradient at p for the hit in `cell`: analytic normals differentiate the cell's
// patch where p lies in it (to 1e-3 voxel: a root lies in its cell up to rounding), else the field.
Vec3 hitGradient(const SplineField& field, NormalMode mode, const Vec3& p, const std::array<int64_t, 3>& cell,
                 PatchCache* patches) {
  if (mode != NormalMode::Analytic) return field.gradient(p, mode);
  constexpr double kSlack = 1e-3;
  const Dims& n = field.dims();
  Vec3 local;
  for (int a = 0; a < 3; ++a) {
    local[a] = p[a] - double(cell[a]);
    if (!(cell[a] >= 0 && cell[a] + 1 < n[a] && local[a] >= -kSlack && local[a] <= 1 + kSlack))
      return field.gradient(p, mode);
  }
  const auto& [i, j, k] = cell;
  if (patches) return bezierPatchSample(patches->patch(field, i, j, k), local).gradient;
  return bezierPatchSample(field.cellBezier(i, j, k), local).gradient;
}
}  // namespace

SurfaceHit implicitSurfaceHit(const SplineField& field, NormalMode mode, const Ray& ray, double t, int surface,
                              const std::array<int64_t, 3>& cell, PatchCache* patches,
                              const Vec3* analyticGradient) {
  SurfaceHit hit;
  hit.t = t;
  hit.position = ray.origin + ray.direction * t;
  hit.surface = surface;
  hit.cell = {int32_t(cell[0]), int32_t(cell[1]), int32_t(cell[2])};
  const Vec3 gradIndex = analyticGradient && mode == NormalMode::Analytic
                             ? *analyticGradient
                             : hitGradient(field, mode, clampedIndexPoint(field, hit.position), cell, patches);
  hit.normal = faceRay(-(field.worldGradientFromIndexGradient() * gradIndex), ray.direction);
  hit.epsilon = secondaryRayEpsilon(field, hit.position, t);
  return hit;
}

SurfaceHit meshSurfaceHit(const TriangleMesh& mesh, bool smoothNormals, const SplineField& field, const Ray& ray,
                          double t, unsigned triangle, float u, float v, int surface) {
  SurfaceHit hit;
  hit.t = t;
  hit.position = ray.origin + ray.direction * t;
  hit.surface = surface;
  const auto& tri = mesh.triangles[triangle];
  auto vec = [](const std::array<float, 3>& a) { return Vec3{a[0], a[1], a[2]}; };
  Vec3 n;
  if (smoothNormals && mesh.normals.size() == mesh.vertices.size()) {
    n = vec(mesh.normals[tri[0]]) * (1.0 - u - v) + vec(mesh.normals[tri[1]]) * u + vec(mesh.normals[tri[2]]) * v;
  } else {
    const Vec3 a = vec(mesh.vertices[tri[0]]);
    n = cross(vec(mesh.vertices[tri[1]]) - a, vec(mesh.vertices[tri[2]]) - a);  // CCW seen from outside
  }
  hit.normal = faceRay(n, ray.direction);
  hit.epsilon = secondaryRayEpsilon(field, hit.position, t);
  return hit;
}

}  // namespace isospline
