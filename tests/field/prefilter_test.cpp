#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <random>
#include <span>
#include <vector>

#include "isospline/field/kernel.h"
#include "isospline/field/prefilter.h"
#include "support/spline_test_util.h"

namespace isospline::test {

namespace {

// (c[k-1] + 4 c[k] + c[k+1]) / 6 with the boundary's extension: the sampled cubic B-spline.
std::vector<double> convolve141(const std::vector<double>& c, Boundary b) {
  const int64_t n = static_cast<int64_t>(c.size());
  std::vector<double> out(n);
  for (int64_t k = 0; k < n; ++k)
    out[k] = (c[foldReference(k - 1, n, b)] + 4 * c[k] + c[foldReference(k + 1, n, b)]) / 6;
  return out;
}

}  // namespace

TEST_CASE("pole and gain of the cubic B-spline prefilter", "[prefilter]") {
  const double z = kBSpline3Pole;
  // z is the root of z^2 + 4z + 1 = 0 inside the unit circle; gain (1 - z)(1 - 1/z) = 6.
  CHECK(z * z + 4 * z + 1 == Approx(0.0).margin(1e-15));
  CHECK(z == Approx(std::sqrt(3.0) - 2.0));
  CHECK((1 - z) * (1 - 1 / z) == Approx(kBSpline3Gain));
}

TEST_CASE("prefilter then [1 4 1]/6 gives back the line, both boundaries", "[prefilter]") {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> uni(-3, 3);
  for (Boundary b : {Boundary::Mirror, Boundary::Periodic}) {
    for (int64_t n : {1, 2, 3, 4, 5, 8, 13, 14, 15, 27, 28, 29, 30, 64, 200}) {
      INFO(boundaryName(b) << " n = " << n);
      std::vector<double> s(n);
      for (double& v : s) v = uni(rng);
      std::vector<double> c = s;
      prefilterLine(c.data(), n, b);
      const std::vector<double> back = convolve141(c, b);
      for (int64_t k = 0; k < n; ++k) CHECK(back[k] == Approx(s[k]).margin(1e-12));
      // And the coefficients equal the dense solve of the same system.
      const std::vector<double> ref = solveInterpolation(s, b);
      for (int64_t k = 0; k < n; ++k) CHECK(c[k] == Approx(ref[k]).margin(1e-12));
    }
  }
}

TEST_CASE("3-D prefilter inverts the separable [1 4 1]/6 convolution", "[prefilter]") {
  // nx = 70 exercises a full 64-lane block plus a partial one in the y and z passes.
  const Dims dims{70, 9, 31};
  for (Boundary b : {Boundary::Mirror, Boundary::Periodic}) {
    INFO(boundaryName(b));
    auto v = randomVolume(dims, 5);
    std::vector<float> c(v->samples.begin(), v->samples.end());
    prefilterVolume(c.data(), dims, b);
    // Convolve back along each axis in double.
    std::vector<double> d(c.begin(), c.end());
    const int64_t stride[3] = {1, dims[0], dims[0] * dims[1]};
    for (int axis = 0; axis < 3; ++axis) {
      std::vector<double> out(d.size());
      for (int64_t k = 0; k < dims[2]; ++k)
        for (int64_t j = 0; j < dims[1]; ++j)
          for (int64_t i = 0; i < dims[0]; ++i) {
            const int64_t idx[3] = {i, j, k};
            const int64_t base = i + dims[0] * (j + dims[1] * k) - idx[axis] * stride[axis];
            const int64_t n = dims[axis];
            const int64_t m = idx[axis];
            out[base + m * stride[axis]] = (d[base + foldReference(m - 1, n, b) * stride[axis]] +
                                            4 * d[base + m * stride[axis]] +
                                            d[base + foldReference(m + 1, n, b) * stride[axis]]) / 6;
          }
      d.swap(out);
    }
    double worst = 0;
    for (std::size_t q = 0; q < d.size(); ++q) worst = std::max(worst, std::abs(d[q] - v->samples[q]));
    CHECK(worst < 2e-6);  // float storage between the passes
  }
}

TEST_CASE("prefilter on a padded grid touches only the interior", "[prefilter]") {
  const Dims dims{5, 4, 3};
  const int64_t px = 9, py = 8;  // padded pitch
  std::vector<float> padded(px * py * 7, 42.0f);
  auto v = randomVolume(dims, 9);
  float* origin = padded.data() + 2 + px * (2 + py * 2);
  for (int64_t k = 0; k < 3; ++k)
    for (int64_t j = 0; j < 4; ++j)
      for (int64_t i = 0; i < 5; ++i) origin[i + px * (j + py * k)] = v->at(i, j, k);
  std::vector<float> dense(v->samples.begin(), v->samples.end());
  prefilterVolume(dense.data(), dims, Boundary::Mirror);
  prefilterGrid(origin, dims, px, px * py, Boundary::Mirror);
  int untouched = 0;
  for (int64_t k = 0; k < 7; ++k)
    for (int64_t j = 0; j < py; ++j)
      for (int64_t i = 0; i < px; ++i) {
        const bool inside = i >= 2 && i < 7 && j >= 2 && j < 6 && k >= 2 && k < 5;
        const float got = padded[i + px * (j + py * k)];
        if (inside)
          CHECK(got == Approx(dense[(i - 2) + 5 * ((j - 2) + 4 * (k - 2))]).margin(1e-6));
        else
          untouched += got == 42.0f;
      }
  CHECK(untouched == px * py * 7 - 5 * 4 * 3);
}

}  // namespace isospline::test

namespace isospline::test {

namespace {

// `samples` filtered along x, then y, then z by prefilterLine on each line, in T, rounded to
// float between the axes (the grid stores floats).
template <class T>
std::vector<float> lineFilteredGrid(std::span<const float> samples, const Dims& dims, Boundary b) {
  std::vector<float> out(samples.begin(), samples.end());
  const int64_t stride[3] = {1, dims[0], dims[0] * dims[1]};
  for (int axis = 0; axis < 3; ++axis) {
    const int64_t n = dims[axis];
    std::vector<T> line(static_cast<std::size_t>(n));
    for (int64_t k = 0; k < dims[2]; ++k)
      for (int64_t j = 0; j < dims[1]; ++j)
        for (int64_t i = 0; i < dims[0]; ++i) {
          const int64_t idx[3] = {i, j, k};
          if (idx[axis] != 0) continue;  // one line per start on this axis
          const int64_t base = i + dims[0] * (j + dims[1] * k);
          for (int64_t m = 0; m < n; ++m) line[m] = out[base + m * stride[axis]];
          prefilterLine(line.data(), n, b);
          for (int64_t m = 0; m < n; ++m) out[base + m * stride[axis]] = static_cast<float>(line[m]);
        }
  }
  return out;
}

}  // namespace

TEST_CASE("3-D prefilter: the bits of the float line filter applied along x, y, z (any ISA the grid runs)",
          "[prefilter]") {
  // The grid's passes run lanes side by side (in AVX2 clones and transposes where the CPU has
  // them); each lane must do exactly prefilterLine's float arithmetic: the coefficients are then
  // the same on every x86-64. 70 x 75 x 13: a whole 64-lane block and a partial one in the y and
  // z passes, two whole groups of 32 x rows and a partial one, x rows not a multiple of 8.
  const Dims dims{70, 75, 13};
  for (Boundary b : {Boundary::Mirror, Boundary::Periodic}) {
    INFO(boundaryName(b));
    auto v = randomVolume(dims, 9);
    std::vector<float> grid(v->samples.begin(), v->samples.end());
    prefilterVolume(grid.data(), dims, b);
    const std::vector<float> ref = lineFilteredGrid<float>(v->samples, dims, b);
    int64_t differing = 0;
    for (std::size_t q = 0; q < ref.size(); ++q) differing += grid[q] != ref[q];
    CHECK(differing == 0);
  }
}

TEST_CASE("3-D prefilter in float: within its rounding bound of the double filter", "[prefilter]") {
  // A float step of the recursion c[k] = s[k] + z c[k-1] rounds twice (the product and the sum),
  // and an error made at step k decays by |z| per later step: a pass errs by at most about
  // 2 u (1 + |z|) / (1 - |z|) max|value| ~ 3.5 u max|value| per recursion, twice a pass, plus the
  // gain's rounding; the next passes amplify what came in by the filter's L-infinity gain
  // sum_k |h[k]| = 3 (h[k] = -6 z / (1 - z^2) z^|k|). Three passes: (1 + 3 + 9) x ~8 u x the
  // largest magnitude, ~100 u; 128 u is the bound (7.6e-6 of the largest sample), far below what
  // a wrong lane or a wrong initial value gives.
  const Dims dims{70, 75, 13};
  const double u = 0x1p-24;
  for (Boundary b : {Boundary::Mirror, Boundary::Periodic}) {
    INFO(boundaryName(b));
    auto v = randomVolume(dims, 3);
    double largest = 0;
    for (float s : v->samples) largest = std::max(largest, double(std::abs(s)));
    std::vector<float> grid(v->samples.begin(), v->samples.end());
    prefilterVolume(grid.data(), dims, b);
    const std::vector<float> ref = lineFilteredGrid<double>(v->samples, dims, b);
    double worst = 0;
    for (std::size_t q = 0; q < ref.size(); ++q) worst = std::max(worst, std::abs(double(grid[q]) - ref[q]));
    CHECK(worst <= 128 * u * largest);
    CHECK(worst > 0);  // float arithmetic indeed (else this test checks nothing new)
    // The bound is tight enough to catch a wrong initial value: one sample changed by 1e-4 of
    // the range moves coefficients nearby by more than it.
    std::vector<float> perturbed(v->samples.begin(), v->samples.end());
    perturbed[dims[0] * dims[1] * 6 + dims[0] * 30 + 35] += float(1e-4 * largest);
    const std::vector<float> off = lineFilteredGrid<double>(perturbed, dims, b);
    double moved = 0;
    for (std::size_t q = 0; q < ref.size(); ++q) moved = std::max(moved, std::abs(double(off[q]) - ref[q]));
    CHECK(moved > 128 * u * largest);
  }
}

}  // namespace isospline::test
