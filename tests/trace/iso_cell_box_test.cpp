// isoCellBox: the per-axis Bezier clip must be conservative (every crossing of the patch lies in
// the box, a cell it calls empty has none) and tight where the math says it is (a plane patch is
// clipped to the plane). Crossings come from dense sampling of the patch by de Casteljau
// (evalCellBezier) and bisection along sign-changing grid edges: independent of the clip.
#include <catch2/catch.hpp>

#include <array>
#include <limits>
#include <algorithm>
#include <cmath>
#include <optional>
#include <random>
#include <vector>

#include "isospline/trace/iso_cell_box.h"
#include "isospline/trace/root_find.h"
#include "support/bezier_reference.h"

namespace isospline::test {

namespace {

using Patch = std::array<float, 64>;

bool inside(const LocalBox& box, const Vec3& x, double slack) {
  for (int a = 0; a < 3; ++a)
    if (x[a] < box.lo[a] - slack || x[a] > box.hi[a] + slack) return false;
  return true;
}

// Control points of the trivariate polynomial g(u, v, w) sampled through its Bezier form: for a
// function of degree <= 3 per axis given by its values at (a/3, b/3, c/3) we would need an
// inverse; planes are simpler: a linear function's control points are its values there.
Patch planePatch(const Vec3& normal, double offset) {
  Patch p;
  for (int c = 0; c < 4; ++c)
    for (int b = 0; b < 4; ++b)
      for (int a = 0; a < 4; ++a)
        p[a + 4 * (b + 4 * c)] = float(dot(normal, Vec3{a / 3.0, b / 3.0, c / 3.0}) - offset);
  return p;
}

}  // namespace

TEST_CASE("isoCellBox holds every sampled crossing of random patches", "[iso_cell_box]") {
  std::mt19937 rng(12345);
  std::uniform_real_distribution<float> value(-1.0f, 1.0f);
  std::uniform_real_distribution<float> shift(-0.6f, 0.6f);
  int clippedEmpty = 0, shrunk = 0, withCrossings = 0;
  for (int trial = 0; trial < 300; ++trial) {
    Patch p;
    // Smooth-ish patches (a random gradient plus noise), so that many cross iso in part of the cell.
    const Vec3 g{value(rng) * 3, value(rng) * 3, value(rng) * 3};
    const double offset = shift(rng) * 3;
    for (int c = 0; c < 4; ++c)
      for (int b = 0; b < 4; ++b)
        for (int a = 0; a < 4; ++a)
          p[a + 4 * (b + 4 * c)] = float(dot(g, Vec3{a / 3.0, b / 3.0, c / 3.0}) + 0.4 * value(rng));
    for (int rounds : {1, 3}) {
      const std::optional<LocalBox> box = isoCellBox(p, offset, rounds);
      const std::vector<Vec3> crossings = sampledCrossings(p, offset, 17);
      CAPTURE(trial, rounds, crossings.size());
      if (!box) {
        ++clippedEmpty;
        CHECK(crossings.empty());
        continue;
      }
      if (!crossings.empty()) ++withCrossings;
      double volume = 1;
      for (int a = 0; a < 3; ++a) {
        CHECK(box->lo[a] >= 0.0);
        CHECK(box->hi[a] <= 1.0);
        CHECK(box->lo[a] <= box->hi[a]);
        volume *= box->hi[a] - box->lo[a];
      }
      if (volume < 0.5) ++shrunk;
      for (const Vec3& x : crossings) {
        CAPTURE(x.x, x.y, x.z);
        CHECK(inside(*box, x, 1e-9));
      }
    }
  }
  // The sample must exercise all outcomes, or the checks above proved little.
  CHECK(clippedEmpty > 10);
  CHECK(shrunk > 50);
  CHECK(withCrossings > 100);
}

TEST_CASE("isoCellBox clips a plane patch to the plane", "[iso_cell_box]") {
  SECTION("axis-aligned plane u = 0.3: a slab of zero width in u, the whole cell in v and w") {
    const auto box = isoCellBox(planePatch({1, 0, 0}, 0.3), 0.0);
    REQUIRE(box);
    CHECK(box->lo.x == Approx(0.3).margin(1e-6));
    CHECK(box->hi.x == Approx(0.3).margin(1e-6));
    CHECK(box->lo.y == 0.0);
    CHECK(box->hi.y == 1.0);
    CHECK(box->lo.z == 0.0);
    CHECK(box->hi.z == 1.0);
  }
  SECTION("a plane cutting off the corner u + v + w = 0.5: the box of the corner triangle") {
    const auto box = isoCellBox(planePatch({1, 1, 1}, 0.5), 0.0, 3);
    REQUIRE(box);
    for (int a = 0; a < 3; ++a) {
      CHECK(box->lo[a] == Approx(0.0).margin(1e-6));
      CHECK(box->hi[a] == Approx(0.5).margin(1e-6));
    }
  }
  SECTION("a plane outside the cell: proved empty although its range nearly reaches iso") {
    CHECK_FALSE(isoCellBox(planePatch({1, 0, 0}, 1.01), 0.0));
    CHECK_FALSE(isoCellBox(planePatch({1, 0, 0}, -0.01), 0.0));
  }
}

TEST_CASE("More clipping rounds prove a cell empty that one round cannot", "[iso_cell_box]") {
  // (u - 1/2)^2 + 1/20 > 0 everywhere, but its cubic Bernstein coefficients
  // 0.3, -1/30, -1/30, 0.3 straddle zero: the Bezier range test and one clip keep the cell.
  Patch p;
  const double coeff[4] = {0.3, 0.05 - 1.0 / 12, 0.05 - 1.0 / 12, 0.3};
  for (int c = 0; c < 4; ++c)
    for (int b = 0; b < 4; ++b)
      for (int a = 0; a < 4; ++a) p[a + 4 * (b + 4 * c)] = float(coeff[a]);
  REQUIRE(sampledCrossings(p, 0.0, 17).empty());
  CHECK(isoCellBox(p, 0.0, 1));
  CHECK_FALSE(isoCellBox(p, 0.0, 8));
}

TEST_CASE("isoCellBox never claims an unbounded patch is empty", "[iso_cell_box]") {
  Patch p = planePatch({1, 0, 0}, 5.0);  // far from iso ...
  p[17] = std::nanf("");                 // ... but one control point is NaN
  const auto box = isoCellBox(p, 0.0);
  REQUIRE(box);
  CHECK(box->lo.x == 0.0);
  CHECK(box->hi.x == 1.0);
}

TEST_CASE("isoCellBox's last net is the contraction of its box, which holds the result, and never one left from an earlier cell",
          "[iso_cell_box]") {
  std::mt19937 rng(4);
  std::uniform_real_distribution<float> value(-1.0f, 1.0f);
  ClipNet net;
  int checked = 0;
  for (int trial = 0; trial < 200; ++trial) {
    Patch p;
    const Vec3 g{value(rng) * 3, value(rng) * 3, value(rng) * 3};
    for (int c = 0; c < 4; ++c)
      for (int b = 0; b < 4; ++b)
        for (int a = 0; a < 4; ++a)
          p[a + 4 * (b + 4 * c)] = float(dot(g, Vec3{a / 3.0, b / 3.0, c / 3.0}) + 0.3 * value(rng));
    const double iso = value(rng);
    const auto box = isoCellBox(p, iso, 3, &net);
    if (!box || !net.valid) continue;
    ++checked;
    double fresh[64];
    subBoxControlNet(p, iso, net.box.lo, net.box.hi, fresh);
    for (int n = 0; n < 64; ++n) CHECK(net.q[std::size_t(n)] == fresh[n]);
    CHECK(inside(net.box, box->lo, 0.0));
    CHECK(inside(net.box, box->hi, 0.0));
  }
  CHECK(checked > 50);
  // One round reads the float slabs only; a NaN patch returns before any round: no net either way.
  Patch plane = planePatch({1, 0, 0}, 0.5);
  REQUIRE(isoCellBox(plane, 0.0, 3, &net));
  REQUIRE(isoCellBox(plane, 0.0, 1, &net));
  CHECK_FALSE(net.valid);
  REQUIRE(isoCellBox(plane, 0.0, 3, &net));
  plane[5] = std::nanf("");
  REQUIRE(isoCellBox(plane, 0.0, 3, &net));
  CHECK_FALSE(net.valid);
}

namespace {

// The first clipping round as it was written before the float slab pass: the net minus iso in
// double, its slab extremes, the hull intervals (a copy kept as the reference).
std::optional<LocalBox> referenceOneRound(const Patch& bezier, double iso) {
  double q[64];
  double scale = std::abs(iso);
  for (int i = 0; i < 64; ++i) {
    if (!std::isfinite(bezier[i])) return LocalBox{};
    q[i] = double(bezier[i]) - iso;
    scale = std::max(scale, std::abs(double(bezier[i])));
  }
  const double margin = 1e-9 * scale;
  auto hull = [](const double y[4], double& lo, double& hi) {
    lo = HUGE_VAL, hi = -HUGE_VAL;
    auto include = [&](double x) { lo = std::min(lo, x), hi = std::max(hi, x); };
    for (int a = 0; a < 4; ++a) {
      if (y[a] <= 0) include(a / 3.0);
      for (int b = a + 1; b < 4; ++b)
        if ((y[a] <= 0) != (y[b] <= 0)) include((a + (b - a) * (y[a] / (y[a] - y[b]))) / 3.0);
    }
  };
  double lo[3][4], hi[3][4];
  for (int axis = 0; axis < 3; ++axis)
    for (int a = 0; a < 4; ++a) lo[axis][a] = HUGE_VAL, hi[axis][a] = -HUGE_VAL;
  for (int c = 0; c < 4; ++c)
    for (int b = 0; b < 4; ++b)
      for (int a = 0; a < 4; ++a) {
        const double v = q[a + 4 * (b + 4 * c)];
        const int index[3] = {a, b, c};
        for (int axis = 0; axis < 3; ++axis)
          lo[axis][index[axis]] = std::min(lo[axis][index[axis]], v), hi[axis][index[axis]] = std::max(hi[axis][index[axis]], v);
      }
  LocalBox box;
  for (int axis = 0; axis < 3; ++axis) {
    double lower[4], upperNegated[4];
    for (int a = 0; a < 4; ++a) lower[a] = lo[axis][a] - margin, upperNegated[a] = -(hi[axis][a] + margin);
    double bLo, bHi, aLo, aHi;
    hull(lower, bLo, bHi);
    hull(upperNegated, aLo, aHi);
    const double l = std::max(bLo, aLo), h = std::min(bHi, aHi);
    if (!(l <= h)) return std::nullopt;
    box.lo[axis] = std::max(0.0, l - 1e-9);
    box.hi[axis] = std::min(1.0, h + 1e-9);
  }
  return box;
}

}  // namespace

TEST_CASE("isoCellBox's first round from float slab extremes equals the double net's", "[iso_cell_box]") {
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  int empty = 0, boxed = 0;
  for (int trial = 0; trial < 20000; ++trial) {
    Patch p;
    const double scale = std::ldexp(1.0, trial % 11 - 5);
    const double offset = unit(rng) * scale;
    for (float& v : p) v = float(offset + 0.4 * scale * unit(rng));
    if (trial % 13 == 0) p[std::size_t(trial % 64)] = 0.0f;
    if (trial % 97 == 0) p[std::size_t(trial % 64)] = std::numeric_limits<float>::quiet_NaN();
    if (trial % 89 == 0) p[std::size_t(trial % 64)] = std::numeric_limits<float>::infinity();
    const double iso = trial % 17 == 0 ? 0.0 : double(float(unit(rng) * 0.3 * scale));
    const auto got = isoCellBox(p, iso, 1), want = referenceOneRound(p, iso);
    CAPTURE(trial, iso);
    REQUIRE(got.has_value() == want.has_value());
    if (!got) {
      ++empty;
      continue;
    }
    ++boxed;
    for (int a = 0; a < 3; ++a) {
      CHECK(got->lo[a] == want->lo[a]);
      CHECK(got->hi[a] == want->hi[a]);
    }
  }
  CHECK(empty > 100);
  CHECK(boxed > 100);
}

}  // namespace isospline::test
