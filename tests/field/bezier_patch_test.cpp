// The value and gradient of a cell's Bezier patch (field/bezier_patch.h): exact on polynomials whose
// control points are known in closed form, equal to the B-spline evaluation of the same cell up to
// the float rounding of the control points, and the same bits from the baseline and AVX2 builds.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "isospline/field/bezier_patch.h"
#include "isospline/field/patch_cache.h"
#include "isospline/field/spline_field.h"
#include "support/spline_test_util.h"

namespace isospline::test {

namespace {

// Control points of f(u, v, w) = g(u) h(v) k(w) with g, h, k of degree <= 3 given by their own
// cubic Bernstein coefficients: the tensor product of the three.
std::array<float, 64> productPatch(const double (&g)[4], const double (&h)[4], const double (&k)[4]) {
  std::array<float, 64> p{};
  for (int c = 0; c < 4; ++c)
    for (int b = 0; b < 4; ++b)
      for (int a = 0; a < 4; ++a) p[std::size_t(a + 4 * (b + 4 * c))] = float(g[a] * h[b] * k[c]);
  return p;
}

}  // namespace

TEST_CASE("patch gradient is exact on polynomials with closed-form control points", "[bezier-patch]") {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> unit(-0.05, 1.05);  // a little outside: extrapolation
  // x = sum_a (a/3) B_a(x) (linear precision), 1 = sum_a B_a, x^3 = B_3.
  const double one[4] = {1, 1, 1, 1}, linear[4] = {0, 1. / 3, 2. / 3, 1}, cube[4] = {0, 0, 0, 1};
  // f = u v^3 (w = 1): grad (v^3, 3 u v^2, 0).
  const auto uvCubed = productPatch(linear, cube, one);
  // f = u + v + w from the sum of three products.
  auto affine = productPatch(linear, one, one);
  const auto py = productPatch(one, linear, one), pz = productPatch(one, one, linear);
  for (std::size_t i = 0; i < 64; ++i) affine[i] += py[i] + pz[i];
  for (int trial = 0; trial < 200; ++trial) {
    const Vec3 x{unit(rng), unit(rng), unit(rng)};
    const FieldSample s = bezierPatchSample(uvCubed, x);
    CHECK(s.value == Approx(x.x * x.y * x.y * x.y).margin(1e-14));
    CHECK(s.gradient.x == Approx(x.y * x.y * x.y).margin(1e-14));
    CHECK(s.gradient.y == Approx(3 * x.x * x.y * x.y).margin(1e-14));
    CHECK(s.gradient.z == Approx(0).margin(1e-14));
    const FieldSample a = bezierPatchSample(affine, x);
    CHECK(a.value == Approx(x.x + x.y + x.z).margin(1e-6));  // 1/3, 2/3 rounded to float
    CHECK(a.gradient.x == Approx(1).epsilon(1e-6));
    CHECK(a.gradient.y == Approx(1).epsilon(1e-6));
    CHECK(a.gradient.z == Approx(1).epsilon(1e-6));
  }
}

TEST_CASE("patch value and gradient equal the B-spline's on the same cell, every reconstruction", "[bezier-patch]") {
  const auto volume = randomVolume({11, 9, 8}, 5);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (Reconstruction r : {Reconstruction::BSplineApprox, Reconstruction::BSplineInterp, Reconstruction::Trilinear}) {
    INFO(reconstructionName(r));
    const SplineField field(volume, r);
    PatchCache cache;
    double worstValue = 0, worstGradient = 0;
    for (int trial = 0; trial < 2000; ++trial) {
      const int64_t i = rng() % 10, j = rng() % 8, k = rng() % 7;
      // Away from the cell faces, where the trilinear gradient jumps and SplineField picks the
      // cell by floor.
      const Vec3 local{0.01 + 0.98 * unit(rng), 0.01 + 0.98 * unit(rng), 0.01 + 0.98 * unit(rng)};
      const Vec3 p{double(i) + local.x, double(j) + local.y, double(k) + local.z};
      const FieldSample expected = field.sample(p);
      const auto& patch = cache.patch(field, i, j, k);
      CHECK(patch == field.cellBezier(i, j, k));
      const FieldSample got = bezierPatchSample(patch, local);
      worstValue = std::max(worstValue, std::abs(got.value - expected.value));
      worstGradient = std::max(worstGradient, length(got.gradient - expected.gradient));
    }
    // The samples are O(1): the control points' float rounding (2^-24 relative) moves the value
    // by ~1e-7 and the gradient by at most 6x that per axis.
    CHECK(worstValue < 1e-6);
    CHECK(worstGradient < 5e-6);
    CHECK(worstGradient > 0);  // the two are computed independently
  }
}

TEST_CASE("patch cache by cell index uses the cell bounds' numbering", "[bezier-patch]") {
  const auto volume = randomVolume({6, 5, 4}, 2);
  const SplineField field(volume, Reconstruction::BSplineInterp);
  PatchCache cache;
  const Dims cells{5, 4, 3};
  for (int64_t k = 0; k < 3; ++k)
    for (int64_t j = 0; j < 4; ++j)
      for (int64_t i = 0; i < 5; ++i) {
        // Looked up first by explicit id, then by index: the second must hit the same entry.
        const auto* byId = &cache.patch(field, uint32_t(i + 5 * (j + 4 * k)), i, j, k);
        CHECK(linearCellId(cells, i, j, k) == uint32_t(i + 5 * (j + 4 * k)));
        CHECK(&cache.patch(field, i, j, k) == byId);
        CHECK(*byId == field.cellBezier(i, j, k));
      }
}

TEST_CASE("patch gradient: the AVX2 build gives the baseline's bits", "[bezier-patch][simd]") {
  std::mt19937 rng(11);
  std::normal_distribution<float> gauss(0, 100);
  std::uniform_real_distribution<double> unit(-0.01, 1.01);
  std::array<float, 64> patch{};
  FieldSample vector;
  if (!detail::bezierPatchSampleAvx2(patch, {0.5, 0.5, 0.5}, vector)) {
    WARN("no AVX2: only the baseline ran");
    return;
  }
  for (int trial = 0; trial < 500; ++trial) {
    for (float& p : patch) p = gauss(rng);
    const Vec3 x{unit(rng), unit(rng), unit(rng)};
    const FieldSample base = detail::bezierPatchSampleBaseline(patch, x);
    REQUIRE(detail::bezierPatchSampleAvx2(patch, x, vector));
    CHECK(vector.value == base.value);
    CHECK(vector.gradient.x == base.gradient.x);
    CHECK(vector.gradient.y == base.gradient.y);
    CHECK(vector.gradient.z == base.gradient.z);
  }
}

TEST_CASE("patch gradients side by side: each is bezierPatchSample's, bit for bit", "[bezier-patch][simd]") {
  std::mt19937 rng(12);
  std::normal_distribution<float> gauss(0, 100);
  std::uniform_real_distribution<double> unit(-0.01, 1.01);
  std::array<float, 64> patch{};
  double x[16] = {}, y[16] = {}, z[16] = {}, gx[16], gy[16], gz[16];
  if (!bezierPatchGradients(patch, 1, x, y, z, gx, gy, gz)) {
    WARN("no AVX-512: bezierPatchGradients declines, the callers take bezierPatchSample");
    return;
  }
  int compared = 0;
  for (int trial = 0; trial < 300; ++trial) {
    for (float& p : patch) p = gauss(rng);
    if (trial % 10 == 0) patch.fill(1150.0f), patch[std::size_t(trial % 64)] = 1151.0f;  // flat CT-like cells
    const int count = 1 + trial % 16;
    for (int i = 0; i < 16; ++i) x[i] = unit(rng), y[i] = unit(rng), z[i] = unit(rng);
    // Points past count may hold anything (the callback leaves them uninitialised): NaN here.
    for (int i = count; i < 16; ++i) x[i] = y[i] = z[i] = std::numeric_limits<double>::quiet_NaN();
    for (int i = 0; i < 16; ++i) gx[i] = gy[i] = gz[i] = -7.0;  // lanes past count stay untouched
    REQUIRE(bezierPatchGradients(patch, count, x, y, z, gx, gy, gz));
    for (int i = 0; i < 16; ++i) {
      if (i >= count) {
        CHECK(gx[i] == -7.0);
        CHECK(gz[i] == -7.0);
        continue;
      }
      const Vec3 want = bezierPatchSample(patch, {x[i], y[i], z[i]}).gradient;
      CHECK(gx[i] == want.x);
      CHECK(gy[i] == want.y);
      CHECK(gz[i] == want.z);
      ++compared;
    }
  }
  CHECK(compared > 2000);
}

}  // namespace isospline::test
