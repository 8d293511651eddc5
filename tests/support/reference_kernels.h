// The reconstruction kernels by their definition, with their first and second derivatives as
// siblings (Teem's NrrdKernel pattern): the reference the per-cell tap weights of
// isospline/field/kernel.h and the spline field are checked against. The library itself
// evaluates only the weights.
#pragma once

namespace isospline::test {

// b3(x) = 1/6 { 4 - 6x^2 + 3|x|^3  for |x| < 1 ; (2-|x|)^3  for 1 <= |x| < 2 ; 0 otherwise }.
// (The paper's eq. 5 prints 4(1-x)^3 + x^3, which does not even sum to one; this is the standard
// form.)
constexpr double bspline3(double x) {
  const double a = x < 0 ? -x : x;
  if (a < 1) return (4 - 6 * a * a + 3 * a * a * a) / 6;
  if (a < 2) {
    const double m = 2 - a;
    return m * m * m / 6;
  }
  return 0;
}

// b3'(x): odd. Inner piece d/dx (4 - 6x^2 + 3x^3)/6 = -2x + 1.5x^2 (x >= 0); outer -(2-x)^2/2.
constexpr double bspline3D(double x) {
  const double s = x < 0 ? -1.0 : 1.0;
  const double a = x < 0 ? -x : x;
  if (a < 1) return s * (-2 * a + 1.5 * a * a);
  if (a < 2) {
    const double m = 2 - a;
    return -s * m * m / 2;
  }
  return 0;
}

// b3''(x): even. Inner piece -2 + 3|x|; outer 2 - |x|.
constexpr double bspline3DD(double x) {
  const double a = x < 0 ? -x : x;
  if (a < 1) return -2 + 3 * a;
  if (a < 2) return 2 - a;
  return 0;
}

// Linear tent: 1 - |x| on |x| < 1. Its derivative is -sign(x) (0 at x = 0, the symmetric choice);
// its second derivative is 0 away from the knots (the Dirac pulses at the knots are dropped).
constexpr double linear(double x) {
  const double a = x < 0 ? -x : x;
  return a < 1 ? 1 - a : 0;
}
constexpr double linearD(double x) {
  if (x <= -1 || x >= 1 || x == 0) return 0;
  return x < 0 ? 1 : -1;
}
constexpr double linearDD(double) { return 0; }

using KernelFunction = double (*)(double);

// A 1-D reconstruction kernel: half-width of its support and three siblings.
struct Kernel {
  const char* name;
  double support;  // the kernel vanishes for |x| >= support
  KernelFunction eval;
  KernelFunction evalD;
  KernelFunction evalDD;
};

inline constexpr Kernel kBSpline3Kernel{"bspline3", 2.0, &bspline3, &bspline3D, &bspline3DD};
inline constexpr Kernel kLinearKernel{"linear", 1.0, &linear, &linearD, &linearDD};

}  // namespace isospline::test
