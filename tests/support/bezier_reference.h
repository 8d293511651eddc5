// The tests' reference value of a cell patch: the tricubic Bezier patch (64 control points, the
// layout of SplineField::cellBezier) evaluated by de Casteljau per axis, independent of the
// root finder's Bernstein forms and of the clip.
#pragma once

#include <array>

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

}  // namespace isospline::test
