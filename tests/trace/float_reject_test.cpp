// The float first pass of the root finder (float_reject.h) changes no decision: on thousands of
// seeded cells of every hard kind (random nets, iso near the net's values, roots near the segment
// ends, double roots and tangent touches, near-tangent rays, tiny segments, CT-like offsets of
// 1e4) a float rejection always coincides with the double pass's own early out, the float
// coefficients lie within their bound of the double ones, and firstCrossingInCell finds a root
// exactly when the double path alone does: the same bits, or, where the float pass isolated the
// root, within the tolerance of it. On well-conditioned cells the bound is tight enough to
// reject most misses and to isolate most roots.
#include "isospline/trace/float_reject.h"

#include <algorithm>
#include <cfloat>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <memory>
#include <random>
#include <string>

#include "isospline/field/spline_field.h"
#include "isospline/trace/root_find.h"
#include "isospline/volume/generators.h"

namespace isospline::test {

namespace {

using Net = std::array<float, 64>;

// Bezier control points of sum c[i][j][k] u^i v^j w^k (i, j, k <= 3): per axis the monomial x^i
// has Bezier coefficients C(a, i) / C(3, i).
Net netFromMonomials(const double (&c)[4][4][4]) {
  const double basis[4][4] = {
      {1, 1, 1, 1}, {0, 1. / 3, 2. / 3, 1}, {0, 0, 1. / 3, 1}, {0, 0, 0, 1}};
  Net p{};
  for (int cc = 0; cc < 4; ++cc)
    for (int b = 0; b < 4; ++b)
      for (int a = 0; a < 4; ++a) {
        double v = 0;
        for (int k = 0; k < 4; ++k)
          for (int j = 0; j < 4; ++j)
            for (int i = 0; i < 4; ++i) v += c[i][j][k] * basis[i][a] * basis[j][b] * basis[k][cc];
        p[a + 4 * (b + 4 * cc)] = static_cast<float>(v);
      }
  return p;
}

struct Case {
  Net net;
  Vec3 cell, o, d;
  double t0, t1, iso;
};

// Totals over a run of cases, by kind.
struct Tally {
  int cases = 0, floatRejects = 0, doubleEarlyOuts = 0, roots = 0;
  int floatRoots = 0, fallbacks = 0;  // roots the float pass isolated; of those, certified in double only
  // Calls the float coefficients' subdivision settled (several sign changes, no double pass):
  // proven rootless, or a root isolated on a half and certified.
  int splitRejects = 0, splitRoots = 0;
  int boundRoots = 0;  // float-pass roots certified by the float coefficients' own values
  double worstBoundUse = 0;  // max |float - double| / bound over the valid bounds
};

bool sameResult(const std::optional<double>& a, const std::optional<double>& b) {
  if (a.has_value() != b.has_value()) return false;
  return !a || std::memcmp(&*a, &*b, sizeof(double)) == 0;
}

// The root finder's tolerance in t (root_find.h): max(kRootToleranceVoxel / |d|, 2 ulp of t).
double toleranceInT(const Vec3& d, double t0, double t1) {
  return std::max(kRootToleranceVoxel / length(d), 2 * DBL_EPSILON * std::max(std::abs(t0), std::abs(t1)));
}

// The three properties on one case, under the float pass's current ISA.
void checkCase(const Case& c, Tally& tally) {
  RootStats withFloat, doubleOnly;
  const auto full = firstCrossingInCell(c.net, c.cell, c.o, c.d, c.t0, c.t1, c.iso, withFloat);
  const auto reference =
      detail::firstCrossingInCellDoubleOnly(c.net, c.cell, c.o, c.d, c.t0, c.t1, c.iso, doubleOnly);
  ++tally.cases;
  tally.floatRejects += int(withFloat.floatRejects);
  tally.doubleEarlyOuts += int(doubleOnly.earlyOuts);
  tally.roots += reference ? 1 : 0;
  CAPTURE(c.t0, c.t1, c.iso, c.o.x, c.o.y, c.o.z, c.d.x, c.d.y, c.d.z);
  // (b) a root exactly when the double path finds one; the same bits unless the float pass
  // isolated it, and then within the tolerance of the double path's (each lies within half of it
  // from the root), and the same counters but the float pass's own.
  REQUIRE(full.has_value() == reference.has_value());
  tally.floatRoots += int(withFloat.floatRoots);
  tally.splitRejects += int(withFloat.floatSplitRejects);
  tally.splitRoots += int(withFloat.floatRoots > 0 && withFloat.subdivisions > 0);
  tally.boundRoots += int(withFloat.floatRootsByBound);
  tally.fallbacks += int(withFloat.floatRootFallbacks);
  if (withFloat.floatRoots == 0) {
    REQUIRE(sameResult(full, reference));
  } else {
    REQUIRE(full);
    REQUIRE(std::abs(*full - *reference) <= toleranceInT(c.d, c.t0, c.t1) * (1 + 1e-9));
    REQUIRE(*full >= c.t0);
    REQUIRE(*full <= c.t1);
  }
  CHECK(withFloat.earlyOuts == doubleOnly.earlyOuts);
  CHECK(withFloat.roots == doubleOnly.roots);
  // (a) a float rejection is the double pass's own early out.
  if (withFloat.floatRejects) {
    REQUIRE(!reference);
    REQUIRE(doubleOnly.earlyOuts == 1);
  }
  // The bound itself: |float - C(9, m) r_m| <= bound_m for the double pass's r_m.
  if (!(c.t0 <= c.t1)) return;
  const SegmentBlossoms blossoms = segmentBlossoms(c.cell, c.o, c.d, c.t0, c.t1);
  const auto pass = detail::floatPass(c.net, blossoms, c.iso);
  if (!pass.boundValid) return;
  const auto r = bernsteinAlongSegment(c.net, c.cell, c.o, c.d, c.t0, c.t1, c.iso);
  constexpr double binom9[10] = {1, 9, 36, 84, 126, 126, 84, 36, 9, 1};
  for (int m = 0; m < 10; ++m) {
    if (!std::isfinite(pass.scaledCoeffs[m])) continue;
    const double error = std::abs(double(pass.scaledCoeffs[m]) - binom9[m] * r[m]);
    CAPTURE(m, pass.scaledCoeffs[m], r[m], pass.scaledBound[m]);
    REQUIRE(error <= pass.scaledBound[m]);
    tally.worstBoundUse = std::max(tally.worstBoundUse, error / pass.scaledBound[m]);
  }
}

// A random point of the cell and a random direction; the segment is the clipped line, widened or
// shortened as `segment` says.
enum class Segment { Clipped, Overhang, Tiny };

bool randomLine(std::mt19937& rng, const Vec3& cell, Segment segment, Case& c) {
  std::uniform_real_distribution<double> uni(0, 1);
  std::normal_distribution<double> gauss;
  c.cell = cell;
  c.o = cell + Vec3{uni(rng), uni(rng), uni(rng)};
  c.d = normalize(Vec3{gauss(rng), gauss(rng), gauss(rng)});
  c.t0 = -2;
  c.t1 = 2;
  if (!clipToBox(c.o, c.d, cell, cell + Vec3{1, 1, 1}, c.t0, c.t1)) return false;
  if (segment == Segment::Overhang) {
    c.t0 = std::nextafter(std::nextafter(c.t0, -10.0), -10.0);
    c.t1 = std::nextafter(std::nextafter(c.t1, 10.0), 10.0);
  } else if (segment == Segment::Tiny) {
    const double length = std::pow(10.0, -9 + 3 * uni(rng));  // 1e-9 .. 1e-6 voxel
    const double start = c.t0 + uni(rng) * (c.t1 - c.t0);
    c.t0 = start;
    c.t1 = start + length;
  }
  return true;
}

Net randomNet(std::mt19937& rng, double offset, double scale) {
  std::uniform_real_distribution<double> uni(-1, 1);
  Net p;
  for (float& v : p) v = static_cast<float>(offset + scale * uni(rng));
  return p;
}

// A random cubic (per axis) polynomial field: smooth over the cell, as reconstructions are.
Net smoothNet(std::mt19937& rng, double offset, double scale) {
  std::uniform_real_distribution<double> uni(-1, 1);
  double c[4][4][4] = {};
  c[0][0][0] = offset;
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4 - i; ++j)
      for (int k = 0; k < 4 - i - j; ++k)
        if (i + j + k > 0) c[i][j][k] += scale * uni(rng) / (i + j + k);
  return netFromMonomials(c);
}

double netValueNear(std::mt19937& rng, const Net& p, double spread) {
  std::uniform_int_distribution<int> pick(0, 63);
  std::uniform_real_distribution<double> uni(-1, 1);
  return p[pick(rng)] + spread * uni(rng);
}

// Puts the start-up ISA back at the end of a scope, also when a REQUIRE throws.
struct RestoreIsa {
  SimdIsa original = floatPassIsa();
  ~RestoreIsa() { detail::setFloatPassIsa(original); }
};

// Runs `body` under every ISA this CPU has.
template <class Body>
void forEachIsa(Body body) {
  const RestoreIsa restore;
  for (SimdIsa isa : {SimdIsa::Scalar, SimdIsa::Sse2, SimdIsa::Avx2, SimdIsa::Avx512}) {
    if (!detail::setFloatPassIsa(isa)) continue;
    CAPTURE(simdIsaName(isa));
    body(isa);
  }
}

}  // namespace

TEST_CASE("float pass: random nets, iso near their values, also CT-like offsets",
          "[root_find][float_reject]") {
  forEachIsa([](SimdIsa) {
    std::mt19937 rng(20261215);
    Tally random, smooth, ct, overhang, tiny;
    for (int trial = 0; trial < 1500; ++trial) {
      Case c;
      const Vec3 cell{double(trial % 7), -3, 11};
      if (randomLine(rng, cell, Segment::Clipped, c)) {
        c.net = randomNet(rng, 0, 1);
        c.iso = netValueNear(rng, c.net, 0.05);
        checkCase(c, random);
        c.net = smoothNet(rng, 0, 1);
        c.iso = netValueNear(rng, c.net, 0.3);
        checkCase(c, smooth);
        // Hounsfield-like: 1e4 plus variations of a few units, iso inside them.
        c.net = smoothNet(rng, 1e4, 40);
        c.iso = netValueNear(rng, c.net, 2);
        checkCase(c, ct);
        c.iso = std::round(c.iso);  // integer isovalues, as on the command line
        checkCase(c, ct);
      }
      if (randomLine(rng, cell, Segment::Overhang, c)) {
        c.net = smoothNet(rng, 0.5, 1);
        c.iso = netValueNear(rng, c.net, 0.2);
        checkCase(c, overhang);
      }
      if (randomLine(rng, cell, Segment::Tiny, c)) {
        c.net = smoothNet(rng, 0, 1);
        c.iso = netValueNear(rng, c.net, 0.1);
        checkCase(c, tiny);
      }
    }
    for (const Tally* t : {&random, &smooth, &ct, &overhang, &tiny}) {
      REQUIRE(t->cases > 1000);
      CHECK(t->worstBoundUse < 1);
      INFO(t->cases << " cases, " << t->doubleEarlyOuts << " double early outs, " << t->floatRejects
                    << " float rejects, " << t->roots << " roots");
      CHECK(t->floatRejects <= t->doubleEarlyOuts);
    }
    // The float coefficients' subdivision ran and was checked against the double path above
    // (17 and 64 of the random nets' cases, 40 and 119 in all, with this seed).
    const int splitRejects = random.splitRejects + smooth.splitRejects + ct.splitRejects + overhang.splitRejects;
    const int splitRoots = random.splitRoots + smooth.splitRoots + ct.splitRoots + overhang.splitRoots;
    CHECK(splitRejects >= 20);
    CHECK(splitRoots >= 60);
    // Both certifications of a float-pass root ran, each checked against the double path above.
    const int boundRoots = random.boundRoots + smooth.boundRoots + ct.boundRoots + overhang.boundRoots;
    const int floatRoots = random.floatRoots + smooth.floatRoots + ct.floatRoots + overhang.floatRoots;
    CHECK(boundRoots >= 100);  // 1825 of 2054 with this seed
    CHECK(floatRoots - boundRoots >= 100);
    CHECK(smooth.roots > 100);  // the cases also exercise the double path's roots
    CHECK(ct.roots > 100);
  });
}

TEST_CASE("float pass: double roots, tangent and near-tangent rays, roots at the segment ends",
          "[root_find][float_reject]") {
  forEachIsa([](SimdIsa) {
    std::mt19937 rng(99);
    std::uniform_real_distribution<double> uni(-1, 1);
    std::normal_distribution<double> gauss;
    Tally squared, sphere, ends;
    const Vec3 cell{2, 5, 8};
    for (int trial = 0; trial < 1500; ++trial) {
      // (a.x + e)^2 with the plane a.x + e = 0 through the cell: every line crossing the plane
      // has a double root there. iso 0 (touch), +tiny (a close pair) or -tiny (just no root).
      {
        const Vec3 a = normalize(Vec3{gauss(rng), gauss(rng), gauss(rng)});
        const Vec3 onPlane{0.5 + 0.4 * uni(rng), 0.5 + 0.4 * uni(rng), 0.5 + 0.4 * uni(rng)};
        const double e = -(a.x * onPlane.x + a.y * onPlane.y + a.z * onPlane.z);
        const double lin[4] = {e, a.x, a.y, a.z};  // constant, u, v, w coefficients
        double c[4][4][4] = {};
        auto index = [](int t) {
          return t == 0   ? std::array{0, 0, 0}
                 : t == 1 ? std::array{1, 0, 0}
                 : t == 2 ? std::array{0, 1, 0}
                          : std::array{0, 0, 1};
        };
        for (int s = 0; s < 4; ++s)
          for (int t = 0; t < 4; ++t) {
            const auto is = index(s), it = index(t);
            c[is[0] + it[0]][is[1] + it[1]][is[2] + it[2]] += lin[s] * lin[t];
          }
        Case k;
        k.net = netFromMonomials(c);
        k.cell = cell;
        k.o = cell + onPlane;
        k.d = normalize(Vec3{gauss(rng), gauss(rng), gauss(rng)});
        k.t0 = -2;
        k.t1 = 2;
        if (clipToBox(k.o, k.d, cell, cell + Vec3{1, 1, 1}, k.t0, k.t1)) {
          for (double iso : {0.0, 1e-7, -1e-7, 1e-12, -1e-12, 1e-4, -1e-4}) {
            k.iso = iso;
            checkCase(k, squared);
          }
        }
      }
      // A sphere R^2 - |x - centre|^2 (inside positive), touched by a line at distance
      // sqrt(R^2 - iso) from the centre, and lines just inside and outside that distance.
      {
        const Vec3 centre{0.5 + 0.2 * uni(rng), 0.5 + 0.2 * uni(rng), 0.5 + 0.2 * uni(rng)};
        const double radius2 = 0.3 + 0.2 * uni(rng);
        double c[4][4][4] = {};
        c[0][0][0] = radius2 - (centre.x * centre.x + centre.y * centre.y + centre.z * centre.z);
        c[1][0][0] = 2 * centre.x;
        c[0][1][0] = 2 * centre.y;
        c[0][0][1] = 2 * centre.z;
        c[2][0][0] = c[0][2][0] = c[0][0][2] = -1;
        Case k;
        k.net = netFromMonomials(c);
        k.cell = cell;
        k.iso = 0.1 + 0.1 * uni(rng);
        const double touch = std::sqrt(radius2 - k.iso);
        k.d = normalize(Vec3{gauss(rng), gauss(rng), gauss(rng)});
        Vec3 side = cross(k.d, Vec3{gauss(rng), gauss(rng), gauss(rng)});
        side = normalize(side);
        for (double rel : {0.0, 1e-9, -1e-9, 1e-6, -1e-6, 1e-3, -1e-3}) {
          k.o = cell + centre + touch * (1 + rel) * side;
          k.t0 = -2;
          k.t1 = 2;
          if (clipToBox(k.o, k.d, cell, cell + Vec3{1, 1, 1}, k.t0, k.t1)) checkCase(k, sphere);
        }
      }
      // A plane crossed by the line at t*, the segment starting or ending within a few ulp or
      // 1e-9..1e-3 of it.
      {
        const Vec3 a = normalize(Vec3{gauss(rng), gauss(rng), gauss(rng)});
        Case k;
        double c[4][4][4] = {};
        c[1][0][0] = a.x;
        c[0][1][0] = a.y;
        c[0][0][1] = a.z;
        k.net = netFromMonomials(c);
        k.cell = cell;
        k.o = cell + Vec3{0.5 + 0.3 * uni(rng), 0.5 + 0.3 * uni(rng), 0.5 + 0.3 * uni(rng)};
        k.d = normalize(Vec3{gauss(rng), gauss(rng), gauss(rng)});
        const Vec3 q = k.o - cell;
        k.iso = a.x * q.x + a.y * q.y + a.z * q.z;  // crossing at t* = 0
        double lo = -2, hi = 2;
        if (!clipToBox(k.o, k.d, cell, cell + Vec3{1, 1, 1}, lo, hi)) continue;
        for (double gap : {0.0, 1e-300, 1e-15, 1e-9, 1e-6, 1e-3}) {
          k.t0 = gap;  // root just before the segment
          k.t1 = hi;
          checkCase(k, ends);
          k.t0 = lo;  // root just after it
          k.t1 = -gap;
          checkCase(k, ends);
        }
      }
    }
    for (const Tally* t : {&squared, &sphere, &ends}) {
      REQUIRE(t->cases > 1000);
      CHECK(t->worstBoundUse < 1);
    }
    CHECK(squared.roots > 100);
    CHECK(ends.roots > 100);
  });
}

TEST_CASE("float pass: degenerate input is never rejected wrongly", "[root_find][float_reject]") {
  forEachIsa([](SimdIsa) {
    std::mt19937 rng(5);
    Tally tally;
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const double inf = std::numeric_limits<double>::infinity();
    for (int trial = 0; trial < 200; ++trial) {
      Case c;
      if (!randomLine(rng, {0, 0, 0}, Segment::Clipped, c)) continue;
      c.net = smoothNet(rng, 0, 1);
      c.iso = 5;  // far above the net: an early out, float-rejected when input is sane
      checkCase(c, tally);
      Case bad = c;
      bad.net[trial % 64] = std::numeric_limits<float>::quiet_NaN();
      checkCase(bad, tally);
      bad = c;
      bad.net[trial % 64] = std::numeric_limits<float>::infinity();
      checkCase(bad, tally);
      bad = c;
      bad.net[trial % 64] = 3e38f;  // finite, overflows the contraction
      checkCase(bad, tally);
      for (double iso : {nan, inf, -inf, 1e200, -1e200, 1e-300}) {
        bad = c;
        bad.iso = iso;
        checkCase(bad, tally);
      }
      bad = c;
      bad.d = {nan, 0, 1};
      checkCase(bad, tally);
      bad = c;
      bad.t1 = c.t0 + 50;  // far outside the cell: column sums way above 2
      checkCase(bad, tally);
      bad = c;
      bad.o = {1e300, 0, 0};
      checkCase(bad, tally);
      bad = c;
      bad.net.fill(1e-40f);  // subnormal control points
      bad.iso = 0;
      checkCase(bad, tally);
    }
    CHECK(tally.floatRejects > 100);  // the sane cases are rejected, so the others were tested
  });
}

TEST_CASE("float pass: roots at extreme magnitudes and offsets", "[root_find][float_reject]") {
  // The float pass's bound and the point values' bound both scale with max |P - iso|: smooth nets
  // scaled by 1e-25 .. 1e25, and offset by 1e6 .. 1e9 times their variation (a CT-like plateau far
  // from 0), iso inside. checkCase holds the root to the double path's (the same existence, within
  // the tolerance). The float pass isolates nearly all roots of the scaled nets (measured: 498 of
  // 511) and none on the plateaus, where its bound exceeds their variation: the double pass
  // decides there.
  forEachIsa([](SimdIsa) {
    std::mt19937 rng(404);
    Tally scaled, offset;
    for (int trial = 0; trial < 1500; ++trial) {
      Case c;
      if (!randomLine(rng, {5, 6, 7}, Segment::Clipped, c)) continue;
      const double scale = std::pow(10.0, -25 + 50 * (trial % 11) / 10.0);
      c.net = smoothNet(rng, 0, scale);
      c.iso = netValueNear(rng, c.net, 0.2 * scale);
      checkCase(c, scaled);
      const double plateau = std::pow(10.0, 6 + trial % 4);
      c.net = smoothNet(rng, plateau, 1);
      c.iso = netValueNear(rng, c.net, 0.2);
      checkCase(c, offset);
    }
    INFO(scaled.roots << " and " << offset.roots << " roots, " << scaled.floatRoots << " and "
                      << offset.floatRoots << " from the float pass");
    CHECK(scaled.roots > 200);
    CHECK(scaled.floatRoots > scaled.roots / 2);
    CHECK(offset.roots > 200);
  });
}

TEST_CASE("blossoms, float pass and double contraction: every ISA computes the same numbers",
          "[root_find][float_reject]") {
  const RestoreIsa restore;
  const SimdIsa original = restore.original;
  if (!detail::setFloatPassIsa(SimdIsa::Avx2) || !detail::setFloatPassIsa(SimdIsa::Sse2)) {
    WARN("no AVX2 or SSE2 on this CPU: only the scalar kernel is tested");
    return;
  }
  // The start-up choice on an AVX2 machine is AVX2, or AVX-512 where the CPU has it (unless
  // ISOSPLINE_ROOT_ISA forces another).
  const char* forced = std::getenv("ISOSPLINE_ROOT_ISA");
  const bool avx512 = detail::setFloatPassIsa(SimdIsa::Avx512);
  if (!avx512) WARN("no AVX-512 on this CPU: its kernel is not tested");
  if (!forced) CHECK(original == (avx512 ? SimdIsa::Avx512 : SimdIsa::Avx2));
  std::mt19937 rng(77);
  int compared = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    Case c;
    if (!randomLine(rng, {0, 0, 0}, Segment::Clipped, c)) continue;
    c.net = trial % 3 == 0   ? randomNet(rng, 0, 1)
            : trial % 3 == 1 ? smoothNet(rng, 0, 1)
                             : smoothNet(rng, 1e4, 40);
    c.iso = netValueNear(rng, c.net, 0.1);
    const SegmentBlossoms blossoms = segmentBlossoms(c.cell, c.o, c.d, c.t0, c.t1);
    struct Run {
      SegmentBlossoms blossoms;
      detail::FloatPassResult pass;
      std::array<double, 10> coeffs;
      std::optional<double> root;
    };
    auto run = [&](SimdIsa isa) {
      REQUIRE(detail::setFloatPassIsa(isa));
      RootStats stats;
      return Run{segmentBlossoms(c.cell, c.o, c.d, c.t0, c.t1), detail::floatPass(c.net, blossoms, c.iso),
                 bernsteinAlongSegment(c.net, c.cell, c.o, c.d, c.t0, c.t1, c.iso),
                 firstCrossingInCell(c.net, c.cell, c.o, c.d, c.t0, c.t1, c.iso, stats)};
    };
    const Run scalar = run(SimdIsa::Scalar);
    for (SimdIsa isa : {SimdIsa::Sse2, SimdIsa::Avx2, SimdIsa::Avx512}) {
      if (isa == SimdIsa::Avx512 && !avx512) continue;
      CAPTURE(simdIsaName(isa));
      const Run other = run(isa);
      REQUIRE(std::memcmp(&other.blossoms, &scalar.blossoms, sizeof(SegmentBlossoms)) == 0);
      REQUIRE(std::memcmp(other.pass.scaledCoeffs.data(), scalar.pass.scaledCoeffs.data(),
                          sizeof(scalar.pass.scaledCoeffs)) == 0);
      REQUIRE(std::memcmp(other.coeffs.data(), scalar.coeffs.data(), sizeof(scalar.coeffs)) == 0);
      REQUIRE(sameResult(other.root, scalar.root));
    }
    ++compared;
  }
  CHECK(compared > 2000);
  // Blossoms at the edges: zeros of both signs, the cell's faces and a few ulp beyond, tiny and
  // huge ends, NaN and infinity (the rows then hold NaN in the same places).
  const double ends[] = {0.0, -0.0, 1.0, 0.5, 0x1p-1074, -0x1p-60, std::nextafter(1.0, 2.0),
                         std::nextafter(0.0, -1.0), 0.3, 1e300, -1e300, NAN, INFINITY};
  for (double u0 : ends)
    for (double u1 : ends) {
      CAPTURE(u0, u1);
      auto blossomsWith = [&](SimdIsa isa) {
        REQUIRE(detail::setFloatPassIsa(isa));
        // x runs from u0 to about u1, y from u1 to about u0, z stays at u0.
        return segmentBlossoms({0, 0, 0}, {u0, u1, u0}, {u1 - u0, u0 - u1, 0}, 0, 1);
      };
      const SegmentBlossoms scalar = blossomsWith(SimdIsa::Scalar), vector = blossomsWith(SimdIsa::Avx2);
      REQUIRE(std::memcmp(&vector, &scalar, sizeof(SegmentBlossoms)) == 0);
    }
}

TEST_CASE("float pass: the bound rejects most misses on ordinary cells",
          "[root_find][float_reject]") {
  // Random lines through the active cells of Marschner-Lobb 48^3 (interpolation spline,
  // iso 0.5), random smooth cells, and CT-like ones: the float pass must prove > 90% of the
  // double early outs (measured: all of them, the worst error using 13% of its bound), and
  // isolate most of the roots.
  GeneratorOptions options;
  options.kind = "marschner-lobb";
  options.size = 48;
  const auto volume = std::make_shared<const Volume>(generateVolume(options));
  const SplineField field(volume, Reconstruction::BSplineInterp);
  std::mt19937 rng(31);
  std::uniform_int_distribution<int> cellIndex(0, 46);
  Tally ml, smooth, ct;
  while (ml.cases < 4000) {
    const int i = cellIndex(rng), j = cellIndex(rng), k = cellIndex(rng);
    const Net net = field.cellBezier(i, j, k);
    const auto [lo, hi] = std::minmax_element(net.begin(), net.end());
    if (!(*lo <= 0.5f && 0.5f <= *hi)) continue;
    Case c;
    if (!randomLine(rng, {double(i), double(j), double(k)}, Segment::Clipped, c)) continue;
    c.net = net;
    c.iso = 0.5;
    checkCase(c, ml);
  }
  while (smooth.cases < 4000) {
    Case c;
    if (!randomLine(rng, {0, 0, 0}, Segment::Clipped, c)) continue;
    c.net = smoothNet(rng, 0, 1);
    c.iso = netValueNear(rng, c.net, 0.2);
    checkCase(c, smooth);
  }
  while (ct.cases < 4000) {  // Hounsfield-like: 1e4 plus smooth variations of tens of units
    Case c;
    if (!randomLine(rng, {0, 0, 0}, Segment::Clipped, c)) continue;
    c.net = smoothNet(rng, 1e4, 40);
    c.iso = std::round(netValueNear(rng, c.net, 5));
    checkCase(c, ct);
  }
  for (const Tally* t : {&ml, &smooth, &ct}) {
    INFO(t->cases << " cases, " << t->doubleEarlyOuts << " double early outs, " << t->floatRejects
                  << " float rejects, " << t->roots << " roots; bound use " << t->worstBoundUse);
    CHECK(t->doubleEarlyOuts > t->cases / 5);
    CHECK(t->floatRejects > 0.9 * t->doubleEarlyOuts);
    // And it isolates most roots (measured: 93-98%, none falling back to the double pass).
    INFO(t->floatRoots << " float roots, " << t->fallbacks << " fallbacks");
    CHECK(t->floatRoots > 0.85 * t->roots);
    CHECK(t->fallbacks <= t->floatRoots / 100);
  }
}

}  // namespace isospline::test
