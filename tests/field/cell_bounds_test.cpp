#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "isospline/field/cell_bounds.h"
#include "support/spline_test_util.h"

namespace isospline::test {

namespace {

const Reconstruction kAll[] = {Reconstruction::BSplineApprox, Reconstruction::BSplineInterp,
                               Reconstruction::Trilinear};

}  // namespace

TEST_CASE("dense samples of every cell lie inside its Bezier bounds", "[cell-bounds]") {
  auto v = randomVolume({9, 8, 7}, 31);
  for (Boundary b : {Boundary::Mirror, Boundary::Periodic})
    for (Reconstruction r : kAll) {
      INFO(boundaryName(b) << " " << reconstructionName(r));
      SplineField field(v, r, b);
      CellBounds bounds(field);
      REQUIRE(bounds.cellCount() == 8 * 7 * 6);
      int outside = 0;
      for (int64_t k = 0; k < 6; ++k)
        for (int64_t j = 0; j < 7; ++j)
          for (int64_t i = 0; i < 8; ++i) {
            const ValueRange range = bounds.bezierRange(i, j, k);
            const int steps = 6;
            for (int c = 0; c <= steps; ++c)
              for (int bb = 0; bb <= steps; ++bb)
                for (int a = 0; a <= steps; ++a) {
                  const double f = field.value(Vec3(i + double(a) / steps, j + double(bb) / steps, k + double(c) / steps));
                  outside += !(range.lo - 1e-9 <= f && f <= range.hi + 1e-9);
                }
          }
      CHECK(outside == 0);
    }
}

TEST_CASE("Bezier bounds are never looser than coefficient bounds", "[cell-bounds]") {
  auto v = randomVolume({10, 9, 8}, 32);
  for (Reconstruction r : kAll) {
    INFO(reconstructionName(r));
    SplineField field(v, r);
    CellBounds bounds(field);
    double widthBezier = 0, widthCoefficients = 0;
    float largest = 0;
    for (float c : field.paddedCoefficients()) largest = std::max(largest, std::abs(c));
    const double floatSlack = 3.6e-7 * largest;
    for (int64_t k = 0; k < 7; ++k)
      for (int64_t j = 0; j < 8; ++j)
        for (int64_t i = 0; i < 9; ++i) {
          // The float patch the root finders use. Rounding to nearest is monotone, so a float
          // bound of the exact points (coefficients, stored range) also bounds these.
          const std::array<float, 64> points = field.cellBezier(i, j, k);
          const double lo = *std::min_element(points.begin(), points.end());
          const double hi = *std::max_element(points.begin(), points.end());
          const ValueRange coeff = bounds.coefficientRange(i, j, k);
          // Each Bezier point is a convex combination of the 4^3 coefficients.
          CHECK(coeff.lo <= lo + 1e-6);
          CHECK(hi <= coeff.hi + 1e-6);
          // The stored (16-bit) range contains the exact one and is at most a step wider.
          const ValueRange stored = bounds.bezierRange(i, j, k);
          CHECK(stored.lo <= lo);
          CHECK(stored.hi >= hi);
          // (plus the float path's slack, gamma_6 max|coefficient|: cell_bounds.cpp)
          CHECK(stored.lo >= lo - 1.01 * bounds.rangeStep() - floatSlack - 1e-6);
          CHECK(stored.hi <= hi + 1.01 * bounds.rangeStep() + floatSlack + 1e-6);
          widthBezier += hi - lo;
          widthCoefficients += coeff.hi - coeff.lo;
        }
    if (r != Reconstruction::Trilinear) CHECK(widthBezier < widthCoefficients);
  }
}

// The exact Bezier control points of cell (i, j, k) of a cubic field, in double from its float
// coefficients (kernel.h's bsplineSegmentToBezier per axis, tensor product): a reference ~1e9
// times more precise than the float sums of the per-cell pass.
std::array<double, 64> exactCellBezier(const SplineField& field, int64_t i, int64_t j, int64_t k) {
  auto weights = [](int n, double w[4]) {  // Bezier point n from taps t-1 .. t+2, times 6
    const double table[4][4] = {{1, 4, 1, 0}, {0, 4, 2, 0}, {0, 2, 4, 0}, {0, 1, 4, 1}};
    for (int t = 0; t < 4; ++t) w[t] = table[n][t] / 6;
  };
  std::array<double, 64> points{};
  for (int c = 0; c < 4; ++c)
    for (int b = 0; b < 4; ++b)
      for (int a = 0; a < 4; ++a) {
        double wa[4], wb[4], wc[4];
        weights(a, wa), weights(b, wb), weights(c, wc);
        double sum = 0;
        for (int tz = 0; tz < 4; ++tz)
          for (int ty = 0; ty < 4; ++ty)
            for (int tx = 0; tx < 4; ++tx)
              sum += wa[tx] * wb[ty] * wc[tz] * double(field.coefficient(i - 1 + tx, j - 1 + ty, k - 1 + tz));
        points[std::size_t(a + 4 * (b + 4 * c))] = sum;
      }
  return points;
}

TEST_CASE("per-cell bounds contain the exact Bezier points, far from zero too", "[cell-bounds]") {
  // The per-cell pass sums in float where its rounding bound is small against the macrocell's
  // range, widened by that bound, and in double elsewhere. Offsets make the float roundings
  // large: at 1e3 + noise the float path runs and its roundings reach a few 16-bit steps (the
  // bound must cover them: without it this fails); at 1e6 + noise the double path runs. The
  // exact points from the coefficients in double, rounded to float, must lie in every stored range.
  for (double offset : {0.0, 1e3, 1e6, -3e4}) {
    for (Reconstruction r : {Reconstruction::BSplineApprox, Reconstruction::BSplineInterp}) {
      INFO("offset " << offset << " " << reconstructionName(r));
      auto v = randomVolume({13, 11, 10}, 77);
      for (float& sample : v->samples) sample = float(offset + double(sample));
      SplineField field(v, r);
      CellBounds bounds(field);
      for (int64_t k = 0; k < 9; ++k)
        for (int64_t j = 0; j < 10; ++j)
          for (int64_t i = 0; i < 12; ++i) {
            const auto points = exactCellBezier(field, i, j, k);
            const ValueRange stored = bounds.bezierRange(i, j, k);
            CAPTURE(i, j, k);
            // Rounded to float as the root finder's patch is (the guarantee of the header: the
            // range holds the float points; rounding to nearest is monotone).
            CHECK(stored.lo <= float(*std::min_element(points.begin(), points.end())));
            CHECK(stored.hi >= float(*std::max_element(points.begin(), points.end())));
          }
    }
  }
}

TEST_CASE("macrocell ranges are the min and max of their support's coefficients", "[cell-bounds]") {
  // Against a loop over each macrocell's support taps. Rows long enough for the vector windows
  // (8 at a time) and their remainders, both boundaries and every reconstruction. The samples are
  // spread widely, so a window one tap too wide or too narrow moves a bound by far more than the
  // one 16-bit step of rounding the stored range may add.
  auto v = randomVolume({150, 37, 29}, 91);
  for (float& sample : v->samples) sample *= 1000;
  for (Boundary b : {Boundary::Mirror, Boundary::Periodic})
    for (Reconstruction r : kAll) {
      INFO(boundaryName(b) << " " << reconstructionName(r));
      SplineField field(v, r, b);
      CellBounds bounds(field);
      const bool cubic = r != Reconstruction::Trilinear;
      const Dims& cells = bounds.cellDims();
      const Dims& macro = bounds.macrocellDims();
      const double step = bounds.rangeStep();
      constexpr int64_t m = CellBounds::kMacrocellCells;
      for (int64_t mk = 0; mk < macro[2]; ++mk)
        for (int64_t mj = 0; mj < macro[1]; ++mj)
          for (int64_t mi = 0; mi < macro[0]; ++mi) {
            const int64_t mIndex[3] = {mi, mj, mk};
            int64_t first[3], last[3];
            for (int a = 0; a < 3; ++a) {
              first[a] = mIndex[a] * m - (cubic ? 1 : 0);
              last[a] = std::min(cells[a], (mIndex[a] + 1) * m) + (cubic ? 1 : 0);
            }
            float lo = field.coefficient(first[0], first[1], first[2]), hi = lo;
            for (int64_t k = first[2]; k <= last[2]; ++k)
              for (int64_t j = first[1]; j <= last[1]; ++j)
                for (int64_t i = first[0]; i <= last[0]; ++i) {
                  lo = std::min(lo, field.coefficient(i, j, k));
                  hi = std::max(hi, field.coefficient(i, j, k));
                }
            const ValueRange stored = bounds.macrocellRange(mi, mj, mk);
            CAPTURE(mi, mj, mk, lo, hi, stored.lo, stored.hi);
            REQUIRE(stored.lo <= lo);
            REQUIRE(stored.hi >= hi);
            REQUIRE(stored.lo >= lo - 1.01 * step);
            REQUIRE(stored.hi <= hi + 1.01 * step);
          }
    }
}

TEST_CASE("active cells: ascending, exactly the cells whose range holds the isovalue", "[cell-bounds]") {
  // A sphere distance field R - r: the active cells of iso 0 hug the sphere.
  auto v = volumeFrom({24, 24, 24}, [](double x, double y, double z) {
    return 8.0 - std::sqrt((x - 11.5) * (x - 11.5) + (y - 11.5) * (y - 11.5) + (z - 11.3) * (z - 11.3));
  });
  for (Reconstruction r : kAll) {
    INFO(reconstructionName(r));
    SplineField field(v, r);
    CellBounds bounds(field);
    for (double iso : {0.0, 2.5, -3.0, 100.0, -100.0}) {
      const std::vector<uint32_t> active = bounds.activeCells(iso);
      std::vector<uint32_t> brute;
      std::size_t coefficientActive = 0;
      for (uint32_t id = 0; id < bounds.cellCount(); ++id) {
        const auto [i, j, k] = bounds.cellIndex(id);
        CHECK(bounds.cellId(i, j, k) == id);
        if (bounds.bezierRange(i, j, k).contains(iso)) brute.push_back(id);
        coefficientActive += bounds.coefficientRange(i, j, k).contains(iso);
      }
      CHECK(active == brute);
      CHECK(std::is_sorted(active.begin(), active.end()));
      CHECK(active.size() <= coefficientActive);
      if (iso == 0.0) {
        // The sphere of radius 8 crosses about 4 pi 8^2 / (cell area) ~ 800-2400 cells.
        CHECK(active.size() > 500);
        CHECK(active.size() < 4000);
      }
      if (std::abs(iso) == 100.0) CHECK(active.empty());
    }
  }
}

TEST_CASE("active cells by macrocell: the same cells, each macrocell's together and ascending", "[cell-bounds]") {
  auto v = volumeFrom({27, 22, 19}, [](double x, double y, double z) {
    return 7.0 - std::sqrt((x - 13.2) * (x - 13.2) + (y - 10.5) * (y - 10.5) + (z - 9.1) * (z - 9.1));
  });
  for (Reconstruction r : kAll) {
    INFO(reconstructionName(r));
    SplineField field(v, r);
    CellBounds bounds(field);
    for (double iso : {0.0, 2.5, -3.0, 100.0}) {
      std::vector<uint32_t> starts;
      CellSelectionStats stats;
      const std::vector<uint32_t> grouped = bounds.activeCellsByMacrocell(iso, starts, &stats);
      REQUIRE(!starts.empty());
      CHECK(starts.front() == 0);
      CHECK(starts.back() == grouped.size());
      const Dims& md = bounds.macrocellDims();
      auto macrocellOf = [&](uint32_t id) {
        const auto c = bounds.cellIndex(id);
        constexpr int64_t m = CellBounds::kMacrocellCells;
        return c[0] / m + md[0] * (c[1] / m + md[1] * (c[2] / m));
      };
      int64_t previous = -1;
      for (std::size_t g = 0; g + 1 < starts.size(); ++g) {
        REQUIRE(starts[g] < starts[g + 1]);  // no empty macrocell listed
        const int64_t m = macrocellOf(grouped[starts[g]]);
        CHECK(m > previous);  // macrocells ascending
        previous = m;
        for (uint32_t n = starts[g]; n < starts[g + 1]; ++n) {
          CHECK(macrocellOf(grouped[n]) == m);
          if (n > starts[g]) CHECK(grouped[n - 1] < grouped[n]);
        }
      }
      std::vector<uint32_t> sorted = grouped;
      std::sort(sorted.begin(), sorted.end());
      CHECK(sorted == bounds.activeCells(iso));
    }
  }
}

TEST_CASE("cell bounds memory: 4 bytes per computed cell, nothing before a selection", "[cell-bounds][memory]") {
  auto v = randomVolume({64, 64, 64}, 33);
  SplineField field(v, Reconstruction::BSplineInterp);
  CellBounds bounds(field);
  constexpr std::size_t edge = CellBounds::kMacrocellCells, block = edge * edge * edge;
  const std::size_t perAxis = (63 + edge - 1) / edge, macrocells = perAxis * perAxis * perAxis;
  CHECK(bounds.computedMacrocells() == 0);
  CHECK(bounds.memoryBytes() == macrocells * 4);
  bounds.activeCells(0.0);  // random data: every macrocell holds 0
  CHECK(bounds.computedMacrocells() == macrocells);
  CHECK(bounds.memoryBytes() == macrocells * (block + 1) * 4);
  const double perVoxel = double(field.memoryBytes() + bounds.memoryBytes()) / double(v->voxelCount());
  CHECK(perVoxel <= 12.0);
}

TEST_CASE("lazy bounds select exactly the cells of the full per-cell pass", "[cell-bounds][lazy]") {
  // A sphere of radius 14 in a 48^3 grid: its surface meets a minority of the macrocells.
  auto v = volumeFrom({48, 48, 48}, [](double x, double y, double z) {
    return 14.0 - std::sqrt((x - 23.2) * (x - 23.2) + (y - 24.1) * (y - 24.1) + (z - 22.7) * (z - 22.7));
  });
  for (Reconstruction r : kAll) {
    INFO(reconstructionName(r));
    SplineField field(v, r);
    CellBounds full(field);
    // The reference: every cell's exact range (bezierRange computes every macrocell).
    auto brute = [&](double iso) {
      std::vector<uint32_t> ids;
      for (uint32_t id = 0; id < full.cellCount(); ++id) {
        const auto [i, j, k] = full.cellIndex(id);
        if (full.bezierRange(i, j, k).contains(iso)) ids.push_back(id);
      }
      return ids;
    };
    // The ends of the coefficients' range (the extremes any cell can reach), and beyond.
    float lo = field.coefficient(0, 0, 0), hi = lo;
    for (int64_t k = -1; k <= 48; ++k)
      for (int64_t j = -1; j <= 48; ++j)
        for (int64_t i = -1; i <= 48; ++i) {
          lo = std::min(lo, field.coefficient(i, j, k));
          hi = std::max(hi, field.coefficient(i, j, k));
        }
    const double isovalues[] = {0.0, 5.0, -9.0, lo, hi, -30.0, 40.0};
    CellBounds lazy(field);
    uint64_t computedBefore = 0;
    for (double iso : isovalues) {
      INFO("iso " << iso);
      CellSelectionStats stats;
      const std::vector<uint32_t> active = lazy.activeCells(iso, &stats);
      CHECK(active == brute(iso));
      CHECK(stats.computedMacrocells + stats.reusedMacrocells == stats.candidateMacrocells);
      CHECK(lazy.computedMacrocells() == computedBefore + stats.computedMacrocells);
      computedBefore = lazy.computedMacrocells();
      if (iso == 0.0) {
        CHECK(stats.reusedMacrocells == 0);  // the first call computes what it needs
        const uint64_t all = uint64_t(lazy.macrocellDims()[0]) * lazy.macrocellDims()[1] * lazy.macrocellDims()[2];
        CHECK(stats.candidateMacrocells < all / 2);  // and that is a minority
      }
    }
    // The same isovalue again reuses every macrocell it needs.
    CellSelectionStats again;
    lazy.activeCells(0.0, &again);
    CHECK(again.computedMacrocells == 0);
    CHECK(again.reusedMacrocells == again.candidateMacrocells);
    CHECK(again.candidateMacrocells > 0);
    // conservativeRange contains the exact range everywhere, computed or not.
    CellBounds fresh(field);
    fresh.activeCells(0.0);
    for (uint32_t id = 0; id < fresh.cellCount(); id += 7) {
      const auto [i, j, k] = fresh.cellIndex(id);
      const ValueRange c = fresh.conservativeRange(i, j, k), e = full.bezierRange(i, j, k);
      CHECK(c.lo <= e.lo);
      CHECK(c.hi >= e.hi);
    }
  }
}

TEST_CASE("constant volumes and single-sample axes", "[cell-bounds][bad-input]") {
  auto v = volumeFrom({5, 5, 5}, [](double, double, double) { return 3.0; });
  SplineField field(v, Reconstruction::BSplineInterp);
  CellBounds bounds(field);
  CHECK(bounds.activeCells(3.0).size() == 64);
  CHECK(bounds.activeCells(3.1).empty());
  CHECK(bounds.activeCells(NAN).empty());
  auto flat = randomVolume({5, 1, 5}, 34);
  SplineField flatField(flat, Reconstruction::BSplineInterp);
  CellBounds flatBounds(flatField);
  CHECK(flatBounds.cellCount() == 0);
  CHECK(flatBounds.activeCells(0.0).empty());
}

}  // namespace isospline::test

namespace isospline::test {

TEST_CASE("quantizeRanges gives quantize's steps, and they round outwards to the nearest steps", "[cell-bounds]") {
  auto v = randomVolume({9, 8, 7}, 33);
  SplineField field(v, Reconstruction::BSplineInterp, Boundary::Mirror);
  CellBounds bounds(field);
  const double origin = bounds.coefficientExtent().lo, step = bounds.rangeStep();
  auto grid = [&](int64_t q) { return origin + double(q) * step; };
  constexpr int64_t kTop = 65535;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> inside(origin - 3 * step, grid(kTop) + 3 * step);
  std::uniform_int_distribution<int64_t> anyStep(0, kTop);
  std::vector<double> lo, hi;
  auto add = [&](double a, double b) { lo.push_back(a), hi.push_back(b); };
  for (int n = 0; n < 20000; ++n) {
    const double a = inside(rng), b = inside(rng);
    add(std::min(a, b), std::max(a, b));
    // On grid values and one float step either side of them, where the rounding decides.
    const double g = grid(anyStep(rng));
    add(g, g);
    add(std::nextafter(g, -1e300), std::nextafter(g, 1e300));
    add(std::nextafter(g, 1e300), std::nextafter(g, 1e300));
  }
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  add(nan, 1), add(1, nan), add(2, 1), add(-inf, inf), add(-1e300, -1e299), add(1e299, 1e300), add(origin, origin),
      add(grid(kTop), grid(kTop));
  lo.push_back(0.5), hi.push_back(0.25);  // an odd count: the last ones one by one
  std::vector<CellBounds::QuantizedRange> many(lo.size());
  bounds.quantizeRanges(lo.data(), hi.data(), lo.size(), many.data());
  int64_t differing = 0, notNearest = 0;
  for (std::size_t q = 0; q < lo.size(); ++q) {
    const CellBounds::QuantizedRange one = bounds.quantize(lo[q], hi[q]);
    differing += !(one == many[q]);
    if (!(lo[q] <= hi[q])) {
      notNearest += !(one.lo == 0 && one.hi == kTop);
      continue;
    }
    // qlo: the largest step at or below lo (0 below the grid); qhi: the smallest at or above hi.
    const bool loNearest = (one.lo == 0 || grid(one.lo) <= lo[q]) && (one.lo == kTop || grid(one.lo + 1) > lo[q]);
    const bool hiNearest = (one.hi == kTop || grid(one.hi) >= hi[q]) && (one.hi == 0 || grid(one.hi - 1) < hi[q]);
    notNearest += !(loNearest && hiNearest);
  }
  CHECK(differing == 0);
  CHECK(notNearest == 0);
}

}  // namespace isospline::test
