#include <catch2/catch.hpp>

#include <cmath>
#include <random>

#include "isospline/field/kernel.h"
#include "support/reference_kernels.h"

namespace isospline::test {

namespace {

// Knots of both kernels lie on the integers; finite differences must not straddle one.
bool nearKnot(double x, double h) { return std::abs(x - std::round(x)) < 2 * h; }

}  // namespace

TEST_CASE("cubic B-spline values from its definition", "[kernel]") {
  // b3(0) = 4/6, b3(+-1) = 1/6, b3(+-2) = 0; b3(1/2) = (4 - 6/4 + 3/8)/6 = 23/48.
  CHECK(bspline3(0.0) == Approx(2.0 / 3.0));
  CHECK(bspline3(1.0) == Approx(1.0 / 6.0));
  CHECK(bspline3(-1.0) == Approx(1.0 / 6.0));
  CHECK(bspline3(2.0) == 0.0);
  CHECK(bspline3(0.5) == Approx(23.0 / 48.0));
  CHECK(bspline3(1.5) == Approx(0.125 / 6.0));
  // b3'(1) = -1/2, b3''(0) = -2, b3''(1) = 1.
  CHECK(bspline3D(1.0) == Approx(-0.5));
  CHECK(bspline3D(-1.0) == Approx(0.5));
  CHECK(bspline3DD(0.0) == Approx(-2.0));
  CHECK(bspline3DD(1.0) == Approx(1.0));
}

TEST_CASE("kernels vanish outside their support and are symmetric", "[kernel]") {
  for (const Kernel& k : {kBSpline3Kernel, kLinearKernel}) {
    INFO(k.name);
    for (double x : {k.support, k.support + 0.01, k.support + 3.0, 100.0}) {
      CHECK(k.eval(x) == 0.0);
      CHECK(k.eval(-x) == 0.0);
      CHECK(k.evalD(x) == 0.0);
      CHECK(k.evalD(-x) == 0.0);
      CHECK(k.evalDD(x) == 0.0);
    }
    for (double x = 0.0; x < k.support + 0.5; x += 0.037) {
      CHECK(k.eval(x) == Approx(k.eval(-x)).margin(1e-15));
      CHECK(k.evalD(x) == Approx(-k.evalD(-x)).margin(1e-15));
      CHECK(k.evalDD(x) == Approx(k.evalDD(-x)).margin(1e-15));
      CHECK(k.eval(x) >= 0.0);
    }
  }
}

TEST_CASE("partition of unity, unit integral and linear reproduction", "[kernel]") {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> uni(-5.0, 5.0);
  for (const Kernel& k : {kBSpline3Kernel, kLinearKernel}) {
    INFO(k.name);
    for (int trial = 0; trial < 200; ++trial) {
      const double x = uni(rng);
      double sum = 0, sumD = 0, sumDD = 0, first = 0;
      for (int m = -10; m <= 10; ++m) {
        sum += k.eval(x - m);
        sumD += k.evalD(x - m);
        sumDD += k.evalDD(x - m);
        first += m * k.eval(x - m);
      }
      CHECK(sum == Approx(1.0).margin(1e-14));
      if (!nearKnot(x, 1e-9)) CHECK(sumD == Approx(0.0).margin(1e-13));
      CHECK(sumDD == Approx(0.0).margin(1e-13));
      // Both kernels are symmetric of degree >= 1: sum_m m k(x - m) = x.
      CHECK(first == Approx(x).margin(1e-13));
    }
    // Integral by the composite Simpson rule on a grid containing the knots (exact for the
    // piecewise cubic pieces).
    const int steps = 4000;
    const double a = -k.support, h = 2 * k.support / steps;
    double integral = k.eval(a) + k.eval(-a);
    for (int s = 1; s < steps; ++s) integral += (s % 2 ? 4 : 2) * k.eval(a + s * h);
    integral *= h / 3;
    CHECK(integral == Approx(1.0).margin(1e-12));
  }
}

TEST_CASE("kernel derivatives match central finite differences", "[kernel]") {
  const double h = 1e-6;
  for (const Kernel& k : {kBSpline3Kernel, kLinearKernel}) {
    INFO(k.name);
    for (double x = -k.support - 0.3; x <= k.support + 0.3; x += 0.0173) {
      if (nearKnot(x, h)) continue;
      INFO("x = " << x);
      CHECK(k.evalD(x) == Approx((k.eval(x + h) - k.eval(x - h)) / (2 * h)).margin(1e-7));
      CHECK(k.evalDD(x) == Approx((k.evalD(x + h) - k.evalD(x - h)) / (2 * h)).margin(1e-6));
    }
  }
}

TEST_CASE("per-cell tap weights are the kernel at the tap offsets", "[kernel]") {
  for (double t = 0.0; t <= 1.0; t += 0.0625) {
    const CubicWeights c = bspline3Weights(t);
    const LinearWeights l = linearWeights(t);
    double sum = 0;
    for (int m = 0; m < 4; ++m) {
      // Tap m sits at offset m - 1 from the cell origin; the point is at t.
      const double x = t - (m - 1);
      CHECK(c.w[m] == Approx(bspline3(x)).margin(1e-15));
      CHECK(c.d[m] == Approx(bspline3D(x)).margin(1e-15));
      CHECK(c.dd[m] == Approx(bspline3DD(x)).margin(1e-15));
      sum += c.w[m];
    }
    CHECK(sum == Approx(1.0));
    CHECK(l.w[0] == Approx(linear(t)));
    CHECK(l.w[1] == Approx(linear(t - 1)));
    // The tent's derivative jumps at the taps, so compare inside the cell only (the weights
    // there are the one-sided derivatives the cell's own segment has).
    if (t > 0 && t < 1) {
      CHECK(l.d[0] == linearD(t));
      CHECK(l.d[1] == linearD(t - 1));
    }
  }
}

}  // namespace isospline::test
