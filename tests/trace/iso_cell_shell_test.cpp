// isoCellShell and segmentMissesShell: the shell must be conservative (every crossing of the patch
// lies in it, and no segment on which the double root finder finds a root is turned away, also
// near-tangent segments and segments that end at their root) and tight where the math says it is
// (a quadratic patch is its own shell, up to the margins). Crossings come from dense sampling by
// de Casteljau (support/bezier_reference.h) and roots from the double pass alone: independent of
// the fit. Shells are built as IsoGeometry builds them (on the last clip round's net), one in four
// on the clipped box's own net.
#include <catch2/catch.hpp>

#include <array>
#include <cmath>
#include <limits>
#include <optional>
#include <random>
#include <vector>

#include "isospline/trace/iso_cell_box.h"
#include "isospline/trace/iso_cell_shell.h"
#include "isospline/trace/float_reject.h"
#include "isospline/trace/root_find.h"
#include "support/bezier_reference.h"

namespace isospline::test {

namespace {

using Patch = std::array<float, 64>;

// The shell's quadratic P at x, by its monomials (not the header's nested form).
double shellValue(const CellShell& s, const Vec3& x) {
  const auto& c = s.coefficients;
  return c[0] + c[1] * x.x + c[2] * x.y + c[3] * x.z + c[4] * x.x * x.x + c[5] * x.y * x.y + c[6] * x.z * x.z +
         c[7] * x.x * x.y + c[8] * x.x * x.z + c[9] * x.y * x.z;
}

// A curved, noisy patch: a random gradient, random quadratic terms and noise on the control points,
// at values around `offset` (the iso the callers use).
Patch randomPatch(std::mt19937& rng, double noise) {
  std::uniform_real_distribution<double> value(-1.0, 1.0);
  const Vec3 g{value(rng) * 3, value(rng) * 3, value(rng) * 3};
  const Vec3 curvature{value(rng) * 4, value(rng) * 4, value(rng) * 4};
  Patch p;
  for (int c = 0; c < 4; ++c)
    for (int b = 0; b < 4; ++b)
      for (int a = 0; a < 4; ++a) {
        const Vec3 x{a / 3.0 - 0.5, b / 3.0 - 0.5, c / 3.0 - 0.5};
        p[a + 4 * (b + 4 * c)] = float(dot(g, x) + curvature.x * x.x * x.x + curvature.y * x.y * x.z +
                                       curvature.z * x.z * x.x + noise * value(rng));
      }
  return p;
}

// The control points of the quadratic q(x) = sum k_t m_t(x) (monomials in the order of
// CellShell): per axis 1, x, x^2 have the cubic Bezier coefficients 1, a / 3, a (a - 1) / 6.
Patch quadraticPatch(const std::array<double, 10>& k) {
  auto e = [](int power, int a) { return power == 0 ? 1.0 : power == 1 ? a / 3.0 : a * (a - 1) / 6.0; };
  constexpr int exponents[10][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {2, 0, 0},
                                    {0, 2, 0}, {0, 0, 2}, {1, 1, 0}, {1, 0, 1}, {0, 1, 1}};
  Patch p;
  for (int c = 0; c < 4; ++c)
    for (int b = 0; b < 4; ++b)
      for (int a = 0; a < 4; ++a) {
        double v = 0;
        for (int t = 0; t < 10; ++t) v += k[t] * e(exponents[t][0], a) * e(exponents[t][1], b) * e(exponents[t][2], c);
        p[a + 4 * (b + 4 * c)] = float(v);
      }
  return p;
}

// The shell as IsoGeometry builds it (3 clip rounds, fitted on the last round's net), or with
// `ownNet` on the clipped box's own net; nullopt when the clip proves the cell empty.
std::optional<CellShell> shellOf(const Patch& p, double iso, bool ownNet) {
  ClipNet net;
  const std::optional<LocalBox> box = isoCellBox(p, iso, 3, &net);
  if (!box) return std::nullopt;
  return isoCellShell(p, iso, *box, ownNet ? nullptr : &net);
}

Vec3 randomUnit(std::mt19937& rng) {
  std::normal_distribution<double> n;
  return normalize(Vec3{n(rng), n(rng), n(rng)});
}

}  // namespace

TEST_CASE("isoCellShell holds every sampled crossing of random patches, and passes every segment through one",
          "[iso_cell_shell]") {
  std::mt19937 rng(2024);
  std::uniform_real_distribution<double> shift(-0.8, 0.8), reach(0.0, 0.5);
  int known = 0, crossingsChecked = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const Patch p = randomPatch(rng, trial % 2 ? 0.05 : 0.4);
    const double iso = shift(rng);
    const std::optional<CellShell> built = shellOf(p, iso, trial % 4 == 3);
    if (!built || built->halfWidthUnits == CellShell::kUnknown) continue;
    const CellShell& shell = *built;
    ++known;
    for (const Vec3& x : sampledCrossings(p, iso, 13)) {
      CAPTURE(trial, x.x, x.y, x.z, shell.halfWidthUnits);
      CHECK(std::abs(shellValue(shell, x)) <= shell.halfWidthUnits);
      // Any segment through the crossing, whether it ends there or passes it.
      const Vec3 d = randomUnit(rng);
      const double before = trial % 3 == 0 ? 0.0 : reach(rng), after = trial % 3 == 1 ? 0.0 : reach(rng);
      CHECK_FALSE(segmentMissesShell(shell, x - d * 0.7, d, 0.7 - before, 0.7 + after));
      ++crossingsChecked;
    }
  }
  CHECK(known > 150);
  CHECK(crossingsChecked > 5000);
}

TEST_CASE("A quadratic patch is its own shell: rays beside a sphere are turned away, rays through it are not",
          "[iso_cell_shell]") {
  // q = |x - c|^2 - r^2 with c = (0.5, 0.5, 0.5), r = 0.3: exact in the tricubic basis.
  const double r = 0.3;
  const Patch p = quadraticPatch({0.75 - r * r, -1, -1, -1, 1, 1, 1, 0, 0, 0});
  const std::optional<CellShell> built = shellOf(p, 0.0, false);
  REQUIRE(built);
  const CellShell& shell = *built;
  REQUIRE(shell.halfWidthUnits != CellShell::kUnknown);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  int beside = 0, through = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    // A line at distance `gap` from the centre, along a random direction d.
    const Vec3 d = randomUnit(rng), side = normalize(cross(d, randomUnit(rng)));
    const double gap = unit(rng) * 0.7;
    const Vec3 centre{0.5, 0.5, 0.5};
    const Vec3 o = centre + side * gap - d * 2;
    double t0 = 0, t1 = std::numeric_limits<double>::infinity();
    if (!clipToCell(o, d, Vec3{0, 0, 0}, t0, t1)) continue;
    const bool misses = segmentMissesShell(shell, o, d, t0, t1);
    CAPTURE(trial, gap);
    if (gap < r - 1e-3) {  // crosses the sphere inside the cell
      CHECK_FALSE(misses);
      ++through;
    } else if (gap > r + 0.02) {  // passes 0.02 voxel beside it: a shell of margins only rejects it
      CHECK(misses);
      ++beside;
    }
  }
  CHECK(through > 500);
  CHECK(beside > 500);
}

TEST_CASE("The shell never turns away a segment on which the double root finder finds a root",
          "[iso_cell_shell][root_find]") {
  std::mt19937 rng(99);
  std::uniform_real_distribution<double> unit(0.0, 1.0), shift(-0.6, 0.6), tiny(-1e-3, 1e-3);
  int roots = 0, rejected = 0, nearTangent = 0;
  for (int trial = 0; trial < 400; ++trial) {
    const Patch p = randomPatch(rng, trial % 2 ? 0.02 : 0.3);
    const double iso = shift(rng);
    const std::optional<CellShell> built = shellOf(p, iso, trial % 4 == 3);
    if (!built) continue;
    const CellShell& shell = *built;
    const Vec3 cell{0, 0, 0};
    auto check = [&](const Vec3& o, const Vec3& d) {
      double t0 = 0, t1 = 10;
      if (!clipToCell(o, d, cell, t0, t1)) return;
      RootStats stats;
      const auto root = detail::firstCrossingInCellDoubleOnly(p, cell, o, d, t0, t1, iso, stats);
      const bool misses = segmentMissesShell(shell, o, d, t0, t1);
      CAPTURE(trial, o.x, o.y, o.z, d.x, d.y, d.z);
      if (root) {
        ++roots;
        CHECK_FALSE(misses);
      }
      rejected += misses;
    };
    // Random rays through the cell.
    for (int n = 0; n < 40; ++n) {
      const Vec3 d = randomUnit(rng);
      check(Vec3{unit(rng), unit(rng), unit(rng)} - d * 2, d);
    }
    // Near-tangent rays: through a crossing, perpendicular to the patch's gradient there, shifted
    // along the gradient by up to 1e-3 (touching, just missing or crossing twice).
    const std::vector<Vec3> crossings = sampledCrossings(p, iso, 7);
    for (std::size_t n = 0; n < crossings.size() && n < 12; ++n) {
      const Vec3& x = crossings[n];
      const double h = 1e-6;
      const Vec3 g{evalCellBezier(p, x.x + h, x.y, x.z) - evalCellBezier(p, x.x - h, x.y, x.z),
                   evalCellBezier(p, x.x, x.y + h, x.z) - evalCellBezier(p, x.x, x.y - h, x.z),
                   evalCellBezier(p, x.x, x.y, x.z + h) - evalCellBezier(p, x.x, x.y, x.z - h)};
      if (!(length(g) > 0)) continue;
      const Vec3 normal = normalize(g), d = normalize(cross(normal, randomUnit(rng)));
      check(x + normal * tiny(rng) - d * 2, d);
      ++nearTangent;
    }
  }
  CHECK(roots > 3000);
  CHECK(rejected > 1000);
  CHECK(nearTangent > 1000);
}

TEST_CASE("segmentsMissShell answers as segmentMissesShell, four segments at a time", "[iso_cell_shell]") {
  // Shells of random curved, noisy patches; segments of random lines through and beside the cell,
  // short and long, some with NaN; every count 1..4.
  std::mt19937 rng(31337);
  std::uniform_real_distribution<double> uni(-0.5, 1.5);
  int shells = 0, missed = 0, kept = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    const Patch p = randomPatch(rng, trial % 3 == 0 ? 0.2 : 0.0);
    const auto shell = shellOf(p, 0.0, false);
    if (!shell || shell->halfWidthUnits == CellShell::kUnknown) continue;
    ++shells;
    for (int batch = 0; batch < 8; ++batch) {
      const int count = 1 + (trial + batch) % 4;
      Vec3 o[4], d[4];
      double t0[4], t1[4];
      for (int l = 0; l < count; ++l) {
        o[l] = Vec3{uni(rng), uni(rng), uni(rng)};
        d[l] = randomUnit(rng) * (batch % 2 ? 1.0 : 0.01);
        t0[l] = -0.5 * uni(rng);
        t1[l] = t0[l] + uni(rng) + 0.5;
        if (rng() % 100 == 0) d[l].x = std::numeric_limits<double>::quiet_NaN();
      }
      const unsigned misses = segmentsMissShell(*shell, o, d, t0, t1, count);
      for (int l = 0; l < count; ++l) {
        const bool scalar = segmentMissesShell(*shell, o[l], d[l], t0[l], t1[l]);
        REQUIRE(bool(misses >> l & 1) == scalar);
        (scalar ? missed : kept) += 1;
      }
      REQUIRE(misses >> count == 0);
    }
  }
  CHECK(shells > 1000);
  CHECK(missed > 2000);
  CHECK(kept > 2000);
  // The unknown shell turns nothing away.
  CellShell unknown;
  const Vec3 o{0.5, 0.5, 0.5}, d{1, 0, 0};
  const double t0 = 0, t1 = 0.1;
  CHECK(segmentsMissShell(unknown, &o, &d, &t0, &t1, 1) == 0);
}

TEST_CASE("segmentsMissShell16 answers as segmentMissesShell for any set of the sixteen lanes", "[iso_cell_shell]") {
  // The same shells and segments as above, the rays by component in index space (a cell away from
  // the origin), random sets of active lanes; under AVX-512 and scalar (the lane-by-lane fallback
  // every other ISA runs).
  const SimdIsa original = floatPassIsa();
  const Vec3 cell{3, -4, 11};
  int missed = 0, kept = 0, isas = 0;
  for (SimdIsa isa : {SimdIsa::Scalar, SimdIsa::Avx512}) {
    if (!detail::setFloatPassIsa(isa)) continue;
    ++isas;
    CAPTURE(simdIsaName(isa));
    std::mt19937 rng(31338);
    std::uniform_real_distribution<double> uni(-0.5, 1.5);
    for (int trial = 0; trial < 1500; ++trial) {
      const Patch p = randomPatch(rng, trial % 3 == 0 ? 0.2 : 0.0);
      const auto shell = shellOf(p, 0.0, false);
      if (!shell || shell->halfWidthUnits == CellShell::kUnknown) continue;
      const unsigned lanes = trial % 5 == 0 ? 0xffffu : unsigned(rng()) & 0xffffu;
      alignas(64) double rays[6][16];
      double t0[16], t1[16];
      for (int l = 0; l < 16; ++l) {
        const Vec3 o = cell + Vec3{uni(rng), uni(rng), uni(rng)};
        Vec3 d = randomUnit(rng) * (l % 2 ? 1.0 : 0.01);
        if (rng() % 100 == 0) d.x = std::numeric_limits<double>::quiet_NaN();
        for (int c = 0; c < 3; ++c) rays[c][l] = o[c], rays[3 + c][l] = d[c];
        t0[l] = -0.5 * uni(rng);
        t1[l] = t0[l] + uni(rng) + 0.5;
      }
      const unsigned misses = segmentsMissShell16(*shell, &rays[0][0], cell, t0, t1, lanes);
      REQUIRE((misses & ~lanes) == 0);
      for (int l = 0; l < 16; ++l) {
        if (!(lanes >> l & 1)) continue;
        const Vec3 o{rays[0][l], rays[1][l], rays[2][l]}, d{rays[3][l], rays[4][l], rays[5][l]};
        const bool scalar = segmentMissesShell(*shell, o - cell, d, t0[l], t1[l]);
        REQUIRE(bool(misses >> l & 1) == scalar);
        (scalar ? missed : kept) += 1;
      }
    }
    CellShell unknown;
    alignas(64) double rays[6][16] = {};
    double t0[16] = {}, t1[16] = {};
    CHECK(segmentsMissShell16(unknown, &rays[0][0], cell, t0, t1, 0xffffu) == 0);
  }
  detail::setFloatPassIsa(original);
  if (isas < 2) WARN("no AVX-512 on this CPU: only the lane-by-lane shell test is tested");
  CHECK(missed > 2000 * isas);
  CHECK(kept > 2000 * isas);
}

TEST_CASE("isoCellShell proves nothing on control points it cannot bound", "[iso_cell_shell]") {
  Patch p{};
  p.fill(0.5f);
  // A constant patch at iso: every point is a crossing.
  CHECK(isoCellShell(p, 0.5, LocalBox{}).halfWidthUnits == CellShell::kUnknown);
  p[17] = std::numeric_limits<float>::quiet_NaN();
  CHECK(isoCellShell(p, 0.0, LocalBox{}).halfWidthUnits == CellShell::kUnknown);
  p[17] = std::numeric_limits<float>::infinity();
  CHECK(isoCellShell(p, 0.0, LocalBox{}).halfWidthUnits == CellShell::kUnknown);
  // And an unknown shell turns nothing away, nor does a NaN ray.
  CHECK_FALSE(segmentMissesShell(CellShell{}, Vec3{0.5, 0.5, -1}, Vec3{0, 0, 1}, 1, 2));
  const Patch plane = quadraticPatch({-0.5, 1, 0, 0, 0, 0, 0, 0, 0, 0});  // x = 0.5
  const CellShell shell = isoCellShell(plane, 0.0, LocalBox{});
  REQUIRE(shell.halfWidthUnits != CellShell::kUnknown);
  CHECK(segmentMissesShell(shell, Vec3{0.9, 0.5, -1}, Vec3{0, 0, 1}, 1, 2));
  const double nan = std::numeric_limits<double>::quiet_NaN();
  CHECK_FALSE(segmentMissesShell(shell, Vec3{nan, 0.5, -1}, Vec3{0, 0, 1}, 1, 2));
}

}  // namespace isospline::test
