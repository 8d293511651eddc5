// The ghost width of a distributed brick (field/prefilter.h, kPrefilterGhostSamples): a brick's
// prefilter started kBrickGhostSamples outside its cells reproduces the whole volume's
// coefficients over every coefficient the brick's cells read, to 1e-7 of the data range.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "isospline/field/prefilter.h"
#include "isospline/field/spline_field.h"
#include "isospline/volume/bricks.h"
#include "isospline/volume/generators.h"
#include "isospline/volume/volume_region.h"
#include "support/spline_test_util.h"

namespace isospline::test {

namespace {

// One float32 step (unit in the last place) at the largest coefficient of `field`.
double largestCoefficientUlp(const SplineField& field) {
  float largest = 0;
  for (float c : field.paddedCoefficients()) largest = std::max(largest, std::abs(c));
  return double(std::nextafter(largest, 2 * largest + 1) - largest);
}

// Float32 coefficients: the whole volume's passes and the brick's round their intermediate
// results (between the x, y and z passes) at different points of the recursion, so even with no
// truncation error left the two may end a few float steps apart. The 1e-7 of the data range is the
// IIR truncation error beyond that rounding (the double-precision line test checks it alone).
constexpr double kFloatStepsAllowed = 4;

// The largest |brick - whole| coefficient over the coefficients each brick's cells read (cells
// lo..hi-1 read coefficients lo-1 .. hi+1), over every brick of a `count`-way split, less the
// float32 rounding allowance.
double worstBrickCoefficientError(const std::shared_ptr<Volume>& whole, int count, int64_t ghost) {
  const SplineField reference(whole, Reconstruction::BSplineInterp, Boundary::Mirror);
  const double rounding = kFloatStepsAllowed * largestCoefficientUlp(reference);
  const BrickLayout layout = splitIntoBricks(whole->dims, count);
  double worst = 0;
  for (const CellBox& brick : layout.bricks) {
    const SampleBox box = ghostedSamples(brick, whole->dims, ghost);
    const SplineField field(std::make_shared<Volume>(cropVolume(*whole, box)), Reconstruction::BSplineInterp,
                            Boundary::Mirror);
    for (int64_t k = brick.lo[2] - 1; k <= brick.hi[2] + 1; ++k)
      for (int64_t j = brick.lo[1] - 1; j <= brick.hi[1] + 1; ++j)
        for (int64_t i = brick.lo[0] - 1; i <= brick.hi[0] + 1; ++i) {
          // Beyond the volume both fields pad by the same mirror rule.
          const double a = reference.coefficient(i, j, k);
          const double b = field.coefficient(i - box.lo[0], j - box.lo[1], k - box.lo[2]);
          worst = std::max(worst, std::abs(a - b));
        }
  }
  return std::max(0.0, worst - rounding);
}

}  // namespace

TEST_CASE("the IIR error of a line started n samples early decays as (2 - sqrt 3)^n", "[prefilter][bricks]") {
  // In double, without float rounding: a line of white noise in [-1, 1] (range 2), filtered whole
  // and from n samples before position 40 on (mirror at the artificial start).
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> uni(-1, 1);
  std::vector<double> line(200);
  for (double& v : line) v = uni(rng);
  std::vector<double> whole = line;
  prefilterLine(whole.data(), int64_t(whole.size()), Boundary::Mirror);
  for (int64_t n : {int64_t{4}, int64_t{8}, int64_t{12}, kPrefilterGhostSamples}) {
    std::vector<double> part(line.begin() + 40 - n, line.end());
    prefilterLine(part.data(), int64_t(part.size()), Boundary::Mirror);
    const double error = std::abs(part[std::size_t(n)] - whole[40]) / 2.0;
    INFO("n = " << n << ": error / range " << error);
    CHECK(error <= 4 * std::pow(-kBSpline3Pole, double(n)));
  }
}

TEST_CASE("brick coefficients match the whole volume's within 1e-7 of the data range", "[prefilter][bricks]") {
  SECTION("white noise, the worst case for the filter's reach") {
    auto noise = randomVolume({61, 47, 53}, 17);  // range 2
    for (int count : {2, 4, 7}) {
      const double error = worstBrickCoefficientError(noise, count, kBrickGhostSamples);
      INFO(count << " bricks: worst error beyond rounding " << error << " of range 2");
      CHECK(error <= 1e-7 * 2);
    }
  }
  SECTION("Marschner-Lobb 64^3") {
    GeneratorOptions options;
    options.kind = "marschner-lobb";
    options.size = 64;
    auto ml = std::make_shared<Volume>(generateVolume(options));
    const auto [lo, hi] = ml->valueRange();
    const double error = worstBrickCoefficientError(ml, 4, kBrickGhostSamples);
    INFO("worst error " << error << " of range " << hi - lo);
    CHECK(error <= 1e-7 * (hi - lo));
  }
  SECTION("too few ghosts are visibly wrong (the test can fail)") {
    auto noise = randomVolume({61, 47, 53}, 17);
    CHECK(worstBrickCoefficientError(noise, 4, 3) > 1e-4);
  }
}

}  // namespace isospline::test
