// The certified per-cell root finder on patches whose roots we know in closed form: control points
// are built from per-axis cubics (monomial -> Bezier by b_i = sum_k C(i,k)/C(3,k) c_k), so every
// expected t below comes from the polynomial, not from the program.
#include "isospline/trace/root_find.h"
#include "isospline/trace/float_reject.h"
#include "support/bezier_reference.h"

#include <catch2/catch.hpp>
#include <algorithm>
#include <bit>
#include <cstdint>
#include <cmath>
#include <deque>
#include <limits>
#include <random>
#include <vector>

namespace isospline::test {

namespace {

using Cubic = std::array<double, 4>;  // Bezier coefficients of one axis' cubic

// Monomial c0 + c1 x + c2 x^2 + c3 x^3 -> cubic Bezier coefficients on [0, 1].
Cubic bezierFromMonomial(double c0, double c1, double c2, double c3) {
  return {c0, c0 + c1 / 3, c0 + 2 * c1 / 3 + c2 / 3, c0 + c1 + c2 + c3};
}
// (x - r0)(x - r1)(x - r2) in Bezier form.
Cubic cubicWithRoots(double r0, double r1, double r2) {
  return bezierFromMonomial(-r0 * r1 * r2, r0 * r1 + r0 * r2 + r1 * r2, -(r0 + r1 + r2), 1);
}
const Cubic kOne{1, 1, 1, 1};
const Cubic kZero{0, 0, 0, 0};

// f(u, v, w) = g(u) h(v) k(w) + gs(u) + hs(v) + ks(w): products and sums of Bernstein forms are
// exact in the tensor basis because the basis sums to 1.
std::array<float, 64> patch(const Cubic& g, const Cubic& h, const Cubic& k, const Cubic& gs = kZero,
                            const Cubic& hs = kZero, const Cubic& ks = kZero) {
  std::array<float, 64> p{};
  for (int c = 0; c < 4; ++c)
    for (int b = 0; b < 4; ++b)
      for (int a = 0; a < 4; ++a)
        p[a + 4 * (b + 4 * c)] = static_cast<float>(g[a] * h[b] * k[c] + gs[a] + hs[b] + ks[c]);
  return p;
}
// Linear field a x + b y + c z + e in cell-local coordinates.
std::array<float, 64> linearPatch(double a, double b, double c, double e) {
  return patch(kZero, kZero, kZero, bezierFromMonomial(e, a, 0, 0), bezierFromMonomial(0, b, 0, 0),
               bezierFromMonomial(0, c, 0, 0));
}

double tolerance(const Vec3& d) { return kRootToleranceVoxel / length(d); }

// All crossings on [t0, t1], by restarting 2 tolerances past each root found.
std::vector<double> allCrossings(const std::array<float, 64>& p, const Vec3& cell, const Vec3& o,
                                 const Vec3& d, double t0, double t1, double iso) {
  std::vector<double> roots;
  RootStats stats;
  for (int guard = 0; guard < 20; ++guard) {
    auto t = firstCrossingInCell(p, cell, o, d, t0, t1, iso, stats);
    if (!t) break;
    roots.push_back(*t);
    t0 = *t + 2 * tolerance(d);
    if (t0 > t1) break;
  }
  return roots;
}

}  // namespace

TEST_CASE("clipToBox: slabs, parallel rays, faces", "[root_find][clip]") {
  const Vec3 lo{0, 0, 0}, hi{1, 1, 1};
  double t0 = 0, t1 = 10;
  SECTION("oblique ray through the box") {
    REQUIRE(clipToBox({-1, 0.5, 0.5}, {1, 0, 0}, lo, hi, t0, t1));
    CHECK(t0 == 1.0);
    CHECK(t1 == 2.0);
  }
  SECTION("negative direction") {
    REQUIRE(clipToBox({2, 0.5, 0.5}, {-1, 0, 0}, lo, hi, t0, t1));
    CHECK(t0 == 1.0);
    CHECK(t1 == 2.0);
  }
  SECTION("parallel and inside, also with -0") {
    REQUIRE(clipToBox({-1, 0.5, 0.5}, {1, -0.0, 0}, lo, hi, t0, t1));
    CHECK(t0 == 1.0);
  }
  SECTION("parallel and outside") {
    CHECK_FALSE(clipToBox({-1, 1.5, 0.5}, {1, 0, 0}, lo, hi, t0, t1));
  }
  SECTION("exactly on a face and on an edge: both neighbours clip") {
    REQUIRE(clipToBox({-1, 1, 0.5}, {1, 0, 0}, lo, hi, t0, t1));
    double s0 = 0, s1 = 10;
    REQUIRE(clipToBox({-1, 1, 1}, {1, 0, 0}, {0, 1, 1}, {1, 2, 2}, s0, s1));
    CHECK(s0 == 1.0);
    CHECK(s1 == 2.0);
  }
  SECTION("diagonal through corners touches the corner cell in a point") {
    REQUIRE(clipToBox({0, 0, 0}, {1, 1, 1}, {1, 1, 1}, {2, 2, 2}, t0, t1));
    CHECK(t0 == 1.0);
    CHECK(t1 == 2.0);
    double s0 = 0, s1 = 10;
    REQUIRE(clipToBox({0, 0, 0}, {1, 1, 0}, {1, 0, 0}, {2, 1, 1}, s0, s1));  // shares only an edge
    CHECK(s0 == 1.0);
    CHECK(s1 == 1.0);
  }
  SECTION("misses, behind the range, NaN") {
    CHECK_FALSE(clipToBox({-1, -1, 0.5}, {1, -1, 0}, lo, hi, t0, t1));
    double s0 = 0, s1 = 0.5;
    CHECK_FALSE(clipToBox({-1, 0.5, 0.5}, {1, 0, 0}, lo, hi, s0, s1));
    const double nan = std::numeric_limits<double>::quiet_NaN();
    CHECK_FALSE(clipToBox({nan, 0.5, 0.5}, {1, 0, 0}, lo, hi, t0, t1));
  }
}

TEST_CASE("clipToCellLanes gives clipToCell's answers and bits, four lanes at a time", "[root_find][clip]") {
  // Random rays through and beside a cell, with directions that are zero (also -0) on some axes,
  // origins on the faces, NaN and infinite components, empty and reversed ranges; every count 1..4.
  std::mt19937 rng(4242);
  std::uniform_real_distribution<double> uni(-1, 2);
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  const Vec3 cell{5, -2, 7};
  auto component = [&](int kind, double v) {
    switch (kind) {
      case 0: return 0.0;
      case 1: return -0.0;
      case 2: return nan;
      case 3: return inf;
      default: return v;
    }
  };
  int met = 0, missed = 0;
  for (int trial = 0; trial < 20000; ++trial) {
    const int count = 1 + trial % 4;
    Vec3 o[4], d[4];
    double t0[4], t1[4], s0[4], s1[4];
    for (int l = 0; l < count; ++l) {
      o[l] = cell + Vec3{uni(rng), uni(rng), uni(rng)};
      if (rng() % 5 == 0) o[l][int(rng() % 3)] = cell[int(rng() % 3)] + double(rng() % 2);  // on a face plane
      d[l] = Vec3{uni(rng), uni(rng), uni(rng)} - Vec3{0.5, 0.5, 0.5};
      for (int a = 0; a < 3; ++a)
        if (rng() % 6 == 0) d[l][a] = component(int(rng() % 8), d[l][a]);
      if (rng() % 50 == 0) o[l].y = nan;
      t0[l] = s0[l] = rng() % 4 == 0 ? -inf : uni(rng) - 1;
      t1[l] = s1[l] = rng() % 4 == 0 ? inf : t0[l] + 3 * uni(rng);
    }
    const unsigned lanes = clipToCellLanes(o, d, count, cell, t0, t1);
    for (int l = 0; l < count; ++l) {
      CAPTURE(trial, l, o[l].x, o[l].y, o[l].z, d[l].x, d[l].y, d[l].z, s0[l], s1[l]);
      const bool meets = clipToCell(o[l], d[l], cell, s0[l], s1[l]);
      REQUIRE(bool(lanes >> l & 1) == meets);
      if (!meets) {
        ++missed;
        continue;
      }
      ++met;
      REQUIRE(std::bit_cast<uint64_t>(t0[l]) == std::bit_cast<uint64_t>(s0[l]));
      REQUIRE(std::bit_cast<uint64_t>(t1[l]) == std::bit_cast<uint64_t>(s1[l]));
    }
    REQUIRE(lanes >> count == 0);
  }
  CHECK(met > 2500);  // 3339 with this seed
  CHECK(missed > 5000);
}

TEST_CASE("clipToCellLanes16 gives clipToCell's answers and bits for any set of the sixteen lanes",
          "[root_find][clip]") {
  // As above, the rays by component and their ranges in float, as a 16-lane Embree packet carries
  // them; random sets of active lanes (none, one half, all). Under AVX-512 (eight lanes a vector)
  // and scalar (its lane-by-lane fallback, which every other ISA runs too).
  const SimdIsa original = floatPassIsa();
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  const Vec3 cell{5, -2, 7};
  int met = 0, missed = 0, isas = 0;
  for (SimdIsa isa : {SimdIsa::Scalar, SimdIsa::Avx512}) {
    if (!detail::setFloatPassIsa(isa)) continue;
    ++isas;
    CAPTURE(simdIsaName(isa));
    std::mt19937 rng(4243);
    std::uniform_real_distribution<double> uni(-1, 2);
    for (int trial = 0; trial < 3000; ++trial) {
      const unsigned lanes = trial % 7 == 0 ? 0xffffu : trial % 7 == 1 ? 0xff00u : unsigned(rng()) & 0xffffu;
      alignas(64) double rays[6][16];
      float tnear[16], tfar[16];
      double t0[16], t1[16];
      for (int l = 0; l < 16; ++l) {
        Vec3 o = cell + Vec3{uni(rng), uni(rng), uni(rng)};
        if (rng() % 5 == 0) o[int(rng() % 3)] = cell[int(rng() % 3)] + double(rng() % 2);  // on a face plane
        Vec3 d = Vec3{uni(rng), uni(rng), uni(rng)} - Vec3{0.5, 0.5, 0.5};
        for (int a = 0; a < 3; ++a) {
          const unsigned kind = rng() % 48;
          if (kind < 8) d[a] = kind < 3 ? 0.0 : kind < 6 ? -0.0 : kind == 6 ? nan : inf;
        }
        if (rng() % 50 == 0) o.y = nan;
        for (int c = 0; c < 3; ++c) rays[c][l] = o[c], rays[3 + c][l] = d[c];
        tnear[l] = rng() % 4 == 0 ? -std::numeric_limits<float>::infinity() : float(uni(rng) - 1);
        tfar[l] = rng() % 4 == 0 ? std::numeric_limits<float>::infinity() : float(double(tnear[l]) + 3 * uni(rng));
      }
      const unsigned meets = clipToCellLanes16(&rays[0][0], lanes, cell, tnear, tfar, t0, t1);
      REQUIRE((meets & ~lanes) == 0);
      for (int l = 0; l < 16; ++l) {
        if (!(lanes >> l & 1)) continue;
        const Vec3 o{rays[0][l], rays[1][l], rays[2][l]}, d{rays[3][l], rays[4][l], rays[5][l]};
        double s0 = tnear[l], s1 = tfar[l];
        CAPTURE(trial, l, o.x, o.y, o.z, d.x, d.y, d.z, s0, s1);
        const bool expected = clipToCell(o, d, cell, s0, s1);
        REQUIRE(bool(meets >> l & 1) == expected);
        if (!expected) {
          ++missed;
          continue;
        }
        ++met;
        REQUIRE(std::bit_cast<uint64_t>(t0[l]) == std::bit_cast<uint64_t>(s0));
        REQUIRE(std::bit_cast<uint64_t>(t1[l]) == std::bit_cast<uint64_t>(s1));
      }
    }
  }
  detail::setFloatPassIsa(original);
  if (isas < 2) WARN("no AVX-512 on this CPU: only the lane-by-lane clip is tested");
  CHECK(met > 1500 * isas);  // 1751 per ISA with this seed
  CHECK(missed > 10000 * isas);
}

TEST_CASE("bernsteinAlongSegment reproduces the patch along the segment", "[root_find]") {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> uni(-1, 1);
  for (int trial = 0; trial < 20; ++trial) {
    std::array<float, 64> p;
    for (float& v : p) v = static_cast<float>(uni(rng));
    const Vec3 cell{3, -2, 5};
    const Vec3 o = cell + Vec3{0.5 + 0.5 * uni(rng), 0.5 + 0.5 * uni(rng), 0.5 + 0.5 * uni(rng)};
    const Vec3 d{uni(rng), uni(rng), uni(rng)};
    const double t0 = -0.3, t1 = 0.4, iso = 0.1;
    const auto c = bernsteinAlongSegment(p, cell, o, d, t0, t1, iso);
    for (double s : {0.0, 0.1, 0.37, 0.5, 0.81, 1.0}) {
      // Degree-9 Bernstein sum sum_m c_m C(9,m) s^m (1-s)^(9-m).
      double value = 0, binom = 1;
      for (int m = 0; m <= 9; ++m) {
        value += c[m] * binom * std::pow(s, m) * std::pow(1 - s, 9 - m);
        binom = binom * (9 - m) / (m + 1);
      }
      const Vec3 q = o + (t0 + s * (t1 - t0)) * d - cell;
      CHECK(value == Approx(evalCellBezier(p, q.x, q.y, q.z) - iso).epsilon(0).margin(1e-12));
    }
  }
}

TEST_CASE("plane crossings give t exactly", "[root_find]") {
  RootStats stats;
  SECTION("f = x: control points a/3 (linear precision of the Bernstein basis)") {
    std::array<float, 64> p{};
    for (int i = 0; i < 64; ++i) p[i] = static_cast<float>((i % 4) / 3.0);
    const Vec3 cell{0, 0, 0}, o{-2, 0.3, 0.7}, d{1, 0, 0};
    auto t = firstCrossingInCell(p, cell, o, d, 2, 3, 0.37, stats);
    REQUIRE(t);
    CHECK(*t == Approx(2.37).epsilon(0).margin(tolerance(d)));
  }
  SECTION("oblique plane, oblique ray, unnormalised direction, a cell away from the origin") {
    const auto p = linearPatch(0.5, 0.25, 0.125, -0.2);
    const Vec3 cell{10, 20, 30}, o{9.5, 20.1, 30.2}, d{2.0, 0.5, 0.75};
    double t0 = 0, t1 = 100;
    REQUIRE(clipToBox(o, d, cell, cell + Vec3{1, 1, 1}, t0, t1));
    const double iso = 0.1;
    // f(o + t d) = 0.5 (ox + t dx - 10) + 0.25 (...) + 0.125 (...) - 0.2 = iso
    const Vec3 q = o - cell;
    const double f0 = 0.5 * q.x + 0.25 * q.y + 0.125 * q.z - 0.2,
                 slope = 0.5 * d.x + 0.25 * d.y + 0.125 * d.z;
    const double expected = (iso - f0) / slope;
    REQUIRE(expected > t0);
    REQUIRE(expected < t1);
    auto t = firstCrossingInCell(p, cell, o, d, t0, t1, iso, stats);
    REQUIRE(t);
    CHECK(*t == Approx(expected).epsilon(0).margin(tolerance(d)));
  }
  SECTION("no crossing: isovalue above the plane's range on the segment") {
    const auto p = linearPatch(1, 0, 0, 0);
    CHECK_FALSE(firstCrossingInCell(p, {0, 0, 0}, {0, 0.5, 0.5}, {1, 0, 0}, 0.0, 0.5, 0.75, stats));
    CHECK(stats.earlyOuts == 1);  // the plane lies below 0.75 all along u in [0, 0.5]
  }
}

TEST_CASE("double and triple roots, roots at the bracket edges", "[root_find]") {
  RootStats stats;
  const Vec3 cell{0, 0, 0}, o{0, 0.4, 0.6}, d{1, 0, 0};
  SECTION("tangent touch: not required, but no hang and no false root when below") {
    // 12 (u - 0.5)^2 = [3, -1, -1, 3] exactly in float.
    const auto p = patch(kZero, kZero, kZero, {3, -1, -1, 3});
    auto touch = firstCrossingInCell(p, cell, o, d, 0, 1, 0.0, stats);
    if (touch) CHECK(*touch == Approx(0.5).epsilon(0).margin(1e-3));
    CHECK_FALSE(firstCrossingInCell(p, cell, o, d, 0, 1, -1e-9, stats));
  }
  SECTION("triple root with a sign change must be found") {
    const auto p =
        patch(kZero, kZero, kZero, cubicWithRoots(0.5, 0.5, 0.5));  // [-1/8, 1/8, -1/8, 1/8]
    auto t = firstCrossingInCell(p, cell, o, d, 0, 1, 0.0, stats);
    REQUIRE(t);
    CHECK(*t == Approx(0.5).epsilon(0).margin(tolerance(d)));
  }
  SECTION("root exactly at t0 and at t1") {
    const auto p = linearPatch(3, 0, 0, 0);  // f = 3u: control points 0 1 2 3, exact in float
    auto atStart = firstCrossingInCell(p, cell, o, d, 0.25, 0.75, 0.75, stats);
    REQUIRE(atStart);
    CHECK(*atStart == Approx(0.25).epsilon(0).margin(tolerance(d)));
    auto atEnd = firstCrossingInCell(p, cell, o, d, 0.25, 0.75, 2.25, stats);
    REQUIRE(atEnd);
    CHECK(*atEnd == Approx(0.75).epsilon(0).margin(tolerance(d)));
    auto point = firstCrossingInCell(p, cell, o, d, 0.5, 0.5, 1.5, stats);  // a one-point segment
    REQUIRE(point);
    CHECK(*point == 0.5);
  }
  SECTION("the first of several roots, even when the end values do not bracket") {
    // (u-0.2)(u-0.5)(u-0.8): three roots; f(0) < 0 and f(1) > 0.
    const auto p = patch(kZero, kZero, kZero, cubicWithRoots(0.2, 0.5, 0.8));
    auto t = firstCrossingInCell(p, cell, o, d, 0, 1, 0.0, stats);
    REQUIRE(t);
    CHECK(*t == Approx(0.2).epsilon(0).margin(tolerance(d)));
    // Two roots in [0.3, 0.9]: the ends have the same sign.
    auto t2 = firstCrossingInCell(p, cell, o, d, 0.3, 0.9, 0.0, stats);
    REQUIRE(t2);
    CHECK(*t2 == Approx(0.5).epsilon(0).margin(tolerance(d)));
  }
}

TEST_CASE("close crossing pairs inside one cell are both found", "[root_find]") {
  const Vec3 cell{4, 4, 4};
  // The field depends on u only: 12 (u - 0.5)^2 - iso has roots u = 0.5 -+ sqrt(iso / 12).
  const auto p = patch(kZero, kZero, kZero, {3, -1, -1, 3});
  const Vec3 d = normalize(Vec3{1, 0.3, 0.2});
  const Vec3 o = cell + Vec3{0, 0.2, 0.3};
  double t0 = 0, t1 = 10;
  REQUIRE(clipToBox(o, d, cell, cell + Vec3{1, 1, 1}, t0, t1));
  for (double halfGap : {0.05, 5e-3, 5e-4, 5e-5}) {
    CAPTURE(halfGap);
    const double iso = 12 * halfGap * halfGap;
    const auto roots = allCrossings(p, cell, o, d, t0, t1, iso);
    REQUIRE(roots.size() == 2);
    CHECK(roots[0] == Approx((0.5 - halfGap) / d.x).epsilon(0).margin(tolerance(d)));
    CHECK(roots[1] == Approx((0.5 + halfGap) / d.x).epsilon(0).margin(tolerance(d)));
  }
}

TEST_CASE("nine simple roots of a degree-9 restriction are enumerated in order", "[root_find]") {
  // g(u) h(v) k(w) along the diagonal u = v = w = s: the union of the three axes' roots.
  const auto p = patch(cubicWithRoots(0.1, 0.5, 0.9), cubicWithRoots(0.2, 0.55, 0.85),
                       cubicWithRoots(0.3, 0.6, 0.7));
  const std::vector<double> expected{0.1, 0.2, 0.3, 0.5, 0.55, 0.6, 0.7, 0.85, 0.9};
  const Vec3 cell{1, 2, 3}, d{1, 1, 1};
  const auto roots = allCrossings(p, cell, cell, d, 0, 1, 0.0);
  REQUIRE(roots.size() == expected.size());
  for (std::size_t i = 0; i < roots.size(); ++i)
    CHECK(roots[i] == Approx(expected[i]).epsilon(0).margin(tolerance(d)));
}

TEST_CASE("degenerate input returns nullopt and never hangs", "[root_find]") {
  RootStats stats;
  const auto p = linearPatch(1, 0, 0, 0);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  CHECK_FALSE(firstCrossingInCell(p, {0, 0, 0}, {0, 0.5, 0.5}, {1, 0, 0}, 0.7, 0.3, 0.5, stats));
  CHECK_FALSE(firstCrossingInCell(p, {0, 0, 0}, {0, 0.5, 0.5}, {nan, 0, 0}, 0, 1, 0.5, stats));
  CHECK_FALSE(firstCrossingInCell(p, {0, 0, 0}, {0, 0.5, 0.5}, {1, 0, 0}, nan, 1, 0.5, stats));
  CHECK_FALSE(firstCrossingInCell(p, {0, 0, 0}, {0, 0.5, 0.5}, {1, 0, 0}, 0, 1, nan, stats));
  auto withNan = p;
  withNan[21] = std::numeric_limits<float>::quiet_NaN();
  CHECK_FALSE(firstCrossingInCell(withNan, {0, 0, 0}, {0, 0.5, 0.5}, {1, 0, 0}, 0, 1, 0.5, stats));
  auto withInf = p;
  withInf[0] = std::numeric_limits<float>::infinity();
  CHECK_FALSE(firstCrossingInCell(withInf, {0, 0, 0}, {0, 0.5, 0.5}, {1, 0, 0}, 0, 1, 0.5, stats));
  // A constant patch equal to the isovalue: every point is a root; the first is t0.
  const auto flat = patch(kOne, kOne, kOne);
  auto t = firstCrossingInCell(flat, {0, 0, 0}, {0, 0.5, 0.5}, {1, 0, 0}, 0.25, 1, 1.0, stats);
  REQUIRE(t);
  CHECK(*t == 0.25);
  // A zero direction: the segment is one point.
  CHECK_FALSE(firstCrossingInCell(p, {0, 0, 0}, {0.2, 0.5, 0.5}, {0, 0, 0}, 0, 1, 0.5, stats));
}

TEST_CASE("random patches: no sign change found by dense sampling is missed", "[root_find]") {
  // Dense sampling at 1e-4 of the segment is the oracle: the finder's root must not lie past the
  // first sampled sign change, and no sampled sign change may precede it.
  std::mt19937 rng(12345);
  std::uniform_real_distribution<double> uni(-1, 1);
  const Vec3 cell{0, 0, 0};
  int withRoot = 0;
  constexpr int kSamples = 10000;
  for (int trial = 0; trial < 150; ++trial) {
    std::array<float, 64> p;
    for (float& v : p) v = static_cast<float>(uni(rng));
    const Vec3 o{0.5 + 0.5 * uni(rng), 0.5 + 0.5 * uni(rng), 0.5 + 0.5 * uni(rng)};
    const Vec3 d = normalize(Vec3{uni(rng), uni(rng), uni(rng)});
    double t0 = -10, t1 = 10;
    REQUIRE(clipToBox(o, d, cell, {1, 1, 1}, t0, t1));
    const double iso = 0.2 * uni(rng);
    RootStats stats;
    const auto root = firstCrossingInCell(p, cell, o, d, t0, t1, iso, stats);
    std::optional<double> sampled;
    auto f = [&](double t) {
      const Vec3 q = o + t * d;
      return evalCellBezier(p, q.x, q.y, q.z) - iso;
    };
    double prev = f(t0);
    for (int i = 1; i <= kSamples && !sampled; ++i) {
      const double t = t0 + (t1 - t0) * i / kSamples;
      const double v = f(t);
      if ((v < 0) != (prev < 0) || prev == 0) sampled = t;
      prev = v;
    }
    CAPTURE(trial, t0, t1, iso);
    if (sampled) {
      ++withRoot;
      REQUIRE(root);
      CHECK(*root <= *sampled + tolerance(d));
      CHECK(*root >= *sampled - (t1 - t0) / kSamples - tolerance(d));
    }
    if (root) CHECK(std::abs(f(*root)) < 1e-3);
  }
  CHECK(withRoot > 20);  // the oracle exercised the finder
}

TEST_CASE("pending roots refined side by side are the one-at-a-time roots, bit for bit",
          "[root_find][packet]") {
  // Searches left pending by beginFirstCrossingInCell on random patches and rays (random
  // coefficients, iso near their values, different tolerances), plus hand-made intervals: an
  // exact zero at the regula falsi start, a root at an end, equal end coefficients, a tolerance
  // below double resolution (every step of the loop), steep and flat roots. refinePendingRoots in
  // batches of every size 1..9 (AVX2 lanes where the CPU has them, the padding lanes of a partial
  // batch included) must give, per root, the bits and the step count of refining it alone.
  std::mt19937 rng(2027);
  std::uniform_real_distribution<double> uni(-1, 1);
  std::vector<PendingRoot> pending;
  std::vector<double> direct;  // firstCrossingInCell's result for the same search
  // A float-pass search points at its patch until refined: every patch stays alive (and put).
  std::deque<std::array<float, 64>> patches;
  const Vec3 cell{0, 0, 0};
  for (int trial = 0; pending.size() < 400 && trial < 20000; ++trial) {
    std::array<float, 64>& p = patches.emplace_back();
    for (float& v : p) v = static_cast<float>(uni(rng));
    const Vec3 o{0.5 + 0.5 * uni(rng), 0.5 + 0.5 * uni(rng), 0.5 + 0.5 * uni(rng)};
    const Vec3 d = (trial % 3 == 0 ? 1e-3 : 1.0) * normalize(Vec3{uni(rng), uni(rng), uni(rng)});
    double t0 = -1e4, t1 = 1e4;
    REQUIRE(clipToBox(o, d, cell, {1, 1, 1}, t0, t1));
    const double iso = 0.3 * uni(rng);
    RootStats stats;
    const RootSearch search = beginFirstCrossingInCell(p, cell, o, d, t0, t1, iso, stats);
    if (!search.pending) continue;
    pending.push_back(*search.pending);
    RootStats again;
    const auto root = firstCrossingInCell(p, cell, o, d, t0, t1, iso, again);
    REQUIRE(root);
    direct.push_back(*root);
  }
  REQUIRE(pending.size() == 400);
  auto interval = [](std::array<double, 10> c, double tolerance) {
    PendingRoot r;
    r.coefficients = c;
    r.tolerance = tolerance;
    r.start = 0.25;
    r.width = 0.5;
    r.t0 = 1;
    r.t1 = 3;
    r.segment = 2;
    r.patch = nullptr;  // a double-pass interval
    return r;
  };
  pending.push_back(interval({-1, -1, -1, -1, -1, 1, 1, 1, 1, 1}, 1e-6));         // f(1/2) = 0 exactly
  pending.push_back(interval({-1, -0.5, 0, 0.5, 1, 1.5, 2, 2.5, 3, 3}, 1e-300));  // every step
  pending.push_back(interval({1, 2, 3, 4, 5, 6, 7, 8, 9, -1e-12}, 1e-9));          // root at the far end
  pending.push_back(interval({-1e-12, 1, 1, 1, 1, 1, 1, 1, 1, 1}, 1e-9));          // root at the near end
  pending.push_back(interval({-2, 3, -1, 0, 0, 0, 0, 0, 0, -2}, 1e-7));            // equal end values
  pending.push_back(interval({-1e-8, -1e-8, -1e-8, -1e-8, 1e8, 1e8, 1e8, 1e8, 1e8, 1e8}, 1e-5));  // steep
  pending.push_back(interval({-1e-9, 1e-9, 1e-9, 1e-9, 1e-9, 1e-9, 1e-9, 1e-9, 1e-9, 1e-9}, 1e-5));  // flat

  // One at a time: the scalar refinement.
  std::vector<double> alone(pending.size());
  std::vector<uint64_t> aloneSteps(pending.size()), aloneByBound(pending.size());
  for (std::size_t i = 0; i < pending.size(); ++i) {
    RootStats stats;
    refinePendingRoots(&pending[i], 1, &alone[i], stats);
    CHECK(stats.roots == 1);
    CHECK(stats.floatRootFallbacks == 0);  // a fallback's double pass would count its own steps
    CHECK(stats.iterations == stats.refineSteps);
    aloneSteps[i] = stats.refineSteps;
    aloneByBound[i] = stats.floatRootsByBound;
  }
  // Most of the float-pass roots are certified by their coefficients' own values, some on the patch.
  const auto byBound = std::count(aloneByBound.begin(), aloneByBound.end(), 1u);
  const auto fromFloat = std::count_if(pending.begin(), pending.end(), [](const PendingRoot& p) { return p.patch; });
  CHECK(byBound > 0);
  CHECK(byBound < fromFloat);
  for (std::size_t i = 0; i < direct.size(); ++i) CHECK(alone[i] == direct[i]);
  for (std::size_t i = direct.size(); i < pending.size(); ++i) {
    CHECK(alone[i] >= pending[i].t0);
    CHECK(alone[i] <= pending[i].t1);
  }
  CHECK(alone[direct.size()] == 2.0);  // the exact zero at s = 0.25 + 0.5 * 0.5

  for (std::size_t batch = 1; batch <= 9; ++batch) {
    CAPTURE(batch);
    for (std::size_t first = 0; first < pending.size(); first += batch) {
      const std::size_t count = std::min(batch, pending.size() - first);
      std::vector<double> roots(count);
      RootStats stats;
      refinePendingRoots(&pending[first], count, roots.data(), stats);
      uint64_t steps = 0, certifiedByBound = 0;
      for (std::size_t i = 0; i < count; ++i) {
        CAPTURE(first + i);
        CHECK(std::bit_cast<uint64_t>(roots[i]) == std::bit_cast<uint64_t>(alone[first + i]));
        steps += aloneSteps[first + i];
        certifiedByBound += aloneByBound[first + i];
      }
      CHECK(stats.roots == count);
      CHECK(stats.refineSteps == steps);
      CHECK(stats.floatRootsByBound == certifiedByBound);  // the lanes' verdicts are the scalar ones
      CHECK(stats.iterations == steps);
    }
  }
}

TEST_CASE("roots from the float pass: certified on the patch, else the double pass decides",
          "[root_find][float_reject]") {
  // Searches the float pass settled with one root carry its float coefficients. Replaced by a
  // polynomial with the same end signs but its root elsewhere (s = 0.9 instead of the patch's),
  // the estimate fails its certification, and the refinement must fall back to the double pass:
  // the root is then the double path's bits. Unchanged, the estimate passes and lies within the
  // tolerance of the double path's root.
  std::mt19937 rng(515);
  std::uniform_real_distribution<double> uni(0, 1);
  const Vec3 cell{3, 1, 4};
  int certified = 0, fellBack = 0;
  for (int trial = 0; trial < 4000 && fellBack < 200; ++trial) {
    // A plane f = x + y / 2 + z / 4 (control points from linear precision), crossed by a random ray.
    const double gx = 1, gy = 0.5, gz = 0.25;
    std::array<float, 64> p;
    for (int c = 0; c < 4; ++c)
      for (int b = 0; b < 4; ++b)
        for (int a = 0; a < 4; ++a) p[a + 4 * (b + 4 * c)] = float((gx * a + gy * b + gz * c) / 3);
    const Vec3 o = cell + Vec3{uni(rng), uni(rng), uni(rng)};
    const Vec3 d = normalize(Vec3{uni(rng) - 0.5, uni(rng) - 0.5, uni(rng) - 0.5});
    double t0 = -10, t1 = 10;
    REQUIRE(clipToBox(o, d, cell, cell + Vec3{1, 1, 1}, t0, t1));
    const double iso = 1.75 * uni(rng);
    RootStats stats;
    const RootSearch search = beginFirstCrossingInCell(p, cell, o, d, t0, t1, iso, stats);
    if (!search.pending || !search.pending->patch) continue;
    RootStats doubleStats;
    const auto reference = detail::firstCrossingInCellDoubleOnly(p, cell, o, d, t0, t1, iso, doubleStats);
    REQUIRE(reference);

    PendingRoot asFound = *search.pending;
    double root;
    RootStats refined;
    refinePendingRoots(&asFound, 1, &root, refined);
    CHECK(refined.floatRoots == 1);
    CHECK(std::abs(root - *reference) <= tolerance(d));
    ++certified;

    // The true root's s; move the estimate's root to about 0.9, with the same end signs.
    const double sTrue = (*reference - t0) / (t1 - t0);
    if (std::abs(sTrue - 0.9) < 0.05) continue;
    PendingRoot wrong = asFound;
    // These coefficients are not the float pass's: nothing bounds their distance from the exact
    // ones, so they may not certify themselves (root_find.h), only the patch can.
    wrong.coefficientMargin = std::numeric_limits<double>::infinity();
    const double c0 = wrong.coefficients[0], c9 = wrong.coefficients[9];
    for (int m = 0; m < 10; ++m) wrong.coefficients[std::size_t(m)] = m < 9 ? c0 * (0.9 - m / 9.0) : c9;
    RootStats fallback;
    double fallbackRoot;
    refinePendingRoots(&wrong, 1, &fallbackRoot, fallback);
    CHECK(fallback.floatRootFallbacks == 1);
    CHECK(fallback.floatRoots == 0);
    CHECK(fallback.roots == 1);
    CHECK(std::bit_cast<uint64_t>(fallbackRoot) == std::bit_cast<uint64_t>(*reference));
    ++fellBack;
  }
  CHECK(certified >= 200);
  CHECK(fellBack >= 200);
}

}  // namespace isospline::test
