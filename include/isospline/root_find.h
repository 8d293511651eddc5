// Certified first-root finding of the spline along a ray inside one cell (issue 5): the patch
// restricted to the ray is a polynomial of degree <= 9 in t; in Bernstein form its coefficients
// bound it, so subdivide where they change sign, then finish with a bracketed Newton-bisection.
#pragma once

#include <array>
#include <cstdint>
#include <optional>

#include "isospline/math.h"

namespace isospline {

// Clips o + t d to the box [lo, hi]; narrows [t0, t1]. False when the segment misses the box.
bool clipToBox(const Vec3& o, const Vec3& d, const Vec3& lo, const Vec3& hi, double& t0, double& t1);

struct RootStats {
  uint64_t iterations = 0;  // subdivisions + Newton/bisection steps
};

// The smallest t in [t0, t1] where the cell's patch (64 Bezier control points, layout of
// SplineField::cellBezier) crosses `iso` along o + t d, in index space with the cell at
// [cellOrigin, cellOrigin + 1]^3. [t0, t1] must already lie inside the cell. Every sign change
// is found (two crossings 1e-4 voxel apart both are); tangent touches may be missed.
// Tolerance |dt| <= max(1e-5 voxel / |d|, 2 ulp of t).
std::optional<double> firstCrossingInCell(const std::array<float, 64>& bezier, const Vec3& cellOrigin,
                                          const Vec3& o, const Vec3& d, double t0, double t1,
                                          double iso, RootStats& stats);

}  // namespace isospline
