#include "isospline/mesh/implicit_distance.h"

#include <tbb/parallel_for.h>

#include <cmath>
#include <limits>

namespace isospline::mesh {

namespace {
constexpr int kMaxNewtonSteps = 30;
// Stop once a step moves less than this many voxels (values carry float precision, so much
// smaller steps are noise).
constexpr double kStepToleranceVoxels = 1e-8;
}  // namespace

ImplicitDistance distanceToImplicit(const SplineField& field, double iso, const Vec3& worldPoint) {
  const Affine& indexFromWorld = field.indexFromWorld();
  const Mat3& gradientToWorld = field.worldGradientFromIndexGradient();
  const Vec3 start = indexFromWorld.point(worldPoint);
  Vec3 p = start;  // index space; steps are taken in world metric and mapped back
  constexpr double nan = std::numeric_limits<double>::quiet_NaN();
  ImplicitDistance result{nan, nan, false};
  for (int step = 0; step < kMaxNewtonSteps; ++step) {
    if (!field.contains(p)) return result;
    const FieldSample s = field.sample(p);
    const Vec3 g = gradientToWorld * s.gradient;
    const double g2 = dot(g, g);
    if (!(g2 > 0)) return result;
    const Vec3 worldStep = g * (-(s.value - iso) / g2);
    const Vec3 indexStep = indexFromWorld.vector(worldStep);
    p += indexStep;
    if (length(indexStep) < kStepToleranceVoxels) {
      result.converged = true;
      break;
    }
  }
  if (!field.contains(p)) return result;
  if (!result.converged) {
    // Accept a walk that ran out of steps only if it did land on the surface.
    const FieldSample s = field.sample(p);
    const double g = length(gradientToWorld * s.gradient);
    if (!(g > 0) || std::abs(s.value - iso) / g > 1e-6 * length(field.worldFromIndex().vector({1, 1, 1})))
      return result;
    result.converged = true;
  }
  result.voxels = length(p - start);
  result.world = length(field.worldFromIndex().vector(p - start));
  return result;
}

std::vector<ImplicitDistance> distancesToImplicit(const SplineField& field, double iso,
                                                  const std::vector<Vec3>& worldPoints) {
  std::vector<ImplicitDistance> out(worldPoints.size());
  tbb::parallel_for(std::size_t(0), worldPoints.size(),
                    [&](std::size_t i) { out[i] = distanceToImplicit(field, iso, worldPoints[i]); });
  return out;
}

}  // namespace isospline::mesh
