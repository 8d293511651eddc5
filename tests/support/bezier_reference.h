// The tests' reference value of a cell patch: the tricubic Bezier patch (64 control points, the
// layout of SplineField::cellBezier) evaluated by de Casteljau per axis, independent of the
// root finder's Bernstein forms and of the clip.
#pragma once

#include <array>
#include <vector>

#include "isospline/core/math.h"

namespace isospline::test {

// The patch at local coordinates (u, v, w) in [0, 1]^3.
inline double evalCellBezier(const std::array<float, 64>& bezier, double u, double v, double w) {
  auto cubic = [](double c0, double c1, double c2, double c3, double x) {
    const double xc = 1 - x;
    const double a = xc * c0 + x * c1, b = xc * c1 + x * c2, c = xc * c2 + x * c3;
    const double ab = xc * a + x * b, bc = xc * b + x * c;
    return xc * ab + x * bc;
  };
  double alongV[4];
  for (int c = 0; c < 4; ++c) {
    double alongU[4];
    for (int b = 0; b < 4; ++b) {
      const float* p = &bezier[4 * (b + 4 * c)];
      alongU[b] = cubic(p[0], p[1], p[2], p[3], u);
    }
    alongV[c] = cubic(alongU[0], alongU[1], alongU[2], alongU[3], v);
  }
  return cubic(alongV[0], alongV[1], alongV[2], alongV[3], w);
}

// Points where the patch equals iso, found on the edges of an n^3 sample grid of the cell whose
// ends have opposite signs (bisected to 1e-12): independent of any clip or bound under test.
inline std::vector<Vec3> sampledCrossings(const std::array<float, 64>& p, double iso, int n) {
  auto f = [&](const Vec3& x) { return evalCellBezier(p, x.x, x.y, x.z) - iso; };
  std::vector<Vec3> crossings;
  const double h = 1.0 / (n - 1);
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const Vec3 a{i * h, j * h, k * h};
        const double fa = f(a);
        for (int axis = 0; axis < 3; ++axis) {
          Vec3 b = a;
          b[axis] += h;
          if (b[axis] > 1 + 1e-12) continue;
          const double fb = f(b);
          if ((fa < 0) == (fb < 0)) continue;
          Vec3 lo = a, hi = b;
          for (int it = 0; it < 45; ++it) {
            const Vec3 mid = (lo + hi) * 0.5;
            if ((f(mid) < 0) == (fa < 0)) lo = mid; else hi = mid;
          }
          crossings.push_back((lo + hi) * 0.5);
        }
      }
  return crossings;
}

}  // namespace isospline::test
