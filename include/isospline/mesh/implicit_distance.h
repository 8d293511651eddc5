// Distance from points to the implicit surface {f = iso} of a spline field, by Newton projection
// along the gradient: x <- x - (f(x) - iso) grad f / |grad f|^2 (world space), which converges
// quadratically to the foot point for points near a regular surface. Core library (no CGAL).
#pragma once

#include <vector>

#include "isospline/core/math.h"
#include "isospline/field/spline_field.h"

namespace isospline::mesh {

struct ImplicitDistance {
  double world = 0;   // |foot - p| in world units
  double voxels = 0;  // the same displacement measured in index space
  bool converged = false;  // false: the gradient vanished or the walk left the grid (NaN distances)
};

ImplicitDistance distanceToImplicit(const SplineField& field, double iso, const Vec3& worldPoint);
// In parallel.
std::vector<ImplicitDistance> distancesToImplicit(const SplineField& field, double iso,
                                                  const std::vector<Vec3>& worldPoints);

}  // namespace isospline::mesh
