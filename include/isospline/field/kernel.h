// The cubic B-spline b3 and the linear "tent" kernel as the per-cell tap weights the evaluator
// uses (docs/conventions.md, "Kernel"): for a point at fraction t in [0,1] of a cell, the 4
// (cubic) or 2 (linear) weights of its taps and their derivatives, computed once per point and
// axis before one tensor-product pass (Teem's gageScl3PFilter). The kernels themselves, by their
// definition, are the tests' reference (tests/support/reference_kernels.h).
//
// b3(x) = 1/6 { 4 - 6x^2 + 3|x|^3  for |x| < 1 ; (2-|x|)^3  for 1 <= |x| < 2 ; 0 otherwise }.
// (The paper's eq. 5 prints 4(1-x)^3 + x^3, which does not even sum to one; this is the standard
// form.)
#pragma once

#include <array>

namespace isospline {

// The four weights of the taps at offsets -1, 0, +1, +2 from the cell origin for a point at
// fraction t of the cell: w[m] = b3(t - (m - 1)), i.e. b3(t+1), b3(t), b3(t-1), b3(t-2).
// Written out as polynomials in t so that no branch runs per tap.
struct CubicWeights {
  std::array<double, 4> w, d, dd;
};

constexpr CubicWeights bspline3Weights(double t) {
  const double s = 1 - t;
  const double t2 = t * t, t3 = t2 * t, s2 = s * s, s3 = s2 * s;
  CubicWeights r{};
  r.w = {s3 / 6, (4 - 6 * t2 + 3 * t3) / 6, (4 - 6 * s2 + 3 * s3) / 6, t3 / 6};
  // d/dt of the above: b3'(t+1) = -(1-t)^2/2, b3'(t) = -2t + 1.5t^2,
  // b3'(t-1) = -b3'(1-t) = 2s - 1.5s^2, b3'(t-2) = t^2/2.
  r.d = {-s2 / 2, -2 * t + 1.5 * t2, 2 * s - 1.5 * s2, t2 / 2};
  // b3''(t+1) = 1-t, b3''(t) = -2+3t, b3''(t-1) = b3''(1-t) = -2+3s, b3''(t-2) = t.
  r.dd = {s, -2 + 3 * t, -2 + 3 * s, t};
  return r;
}

// The two weights of the taps at offsets 0, +1 for the linear kernel.
struct LinearWeights {
  std::array<double, 2> w, d;
};

constexpr LinearWeights linearWeights(double t) { return {{1 - t, t}, {-1, 1}}; }

// One cubic B-spline segment in Bezier form (docs/conventions.md, "Per-cell bounds"): on [k, k+1]
// the spline sum_m c_m b3(x - m) with coefficients c0..c3 at k-1..k+2 equals the cubic Bezier curve
// with control points b0 = (c0+4c1+c2)/6, b1 = (4c1+2c2)/6, b2 = (2c1+4c2)/6, b3 = (c1+4c2+c3)/6.
template <class T>
constexpr void bsplineSegmentToBezier(const T c[4], T b[4]) {
  b[0] = (c[0] + 4 * c[1] + c[2]) / 6;
  b[1] = (4 * c[1] + 2 * c[2]) / 6;
  b[2] = (2 * c[1] + 4 * c[2]) / 6;
  b[3] = (c[1] + 4 * c[2] + c[3]) / 6;
}

}  // namespace isospline
