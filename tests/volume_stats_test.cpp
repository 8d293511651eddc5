#include <catch2/catch.hpp>

#include <algorithm>
#include <random>

#include "isospline/volume_stats.h"

using namespace isospline;

TEST_CASE("percentiles interpolate between order statistics like numpy", "[volume_stats]") {
  Volume v;
  v.allocate({10, 10, 1});
  for (int i = 0; i < 100; ++i) v.samples[i] = float(99 - i);  // 0..99 in reverse
  std::shuffle(v.samples.begin(), v.samples.end(), std::mt19937(4));
  const VolumeStatistics s = computeStatistics(v);
  // numpy.percentile(range(100), [1, 50, 99]) = rank p/100 * 99: 0.99, 49.5, 98.01.
  CHECK(s.min == 0);
  CHECK(s.max == 99);
  CHECK(s.p1 == Approx(0.99));
  CHECK(s.p50 == Approx(49.5));
  CHECK(s.p99 == Approx(98.01));
  CHECK(!s.sampled);
  CHECK(!s.hounsfield);

  // Above maxExact only every k-th sample enters the percentiles.
  const VolumeStatistics half = computeStatistics(v, 50);
  CHECK(half.sampled);
  CHECK(half.min == 0);  // min/max always use every sample
  CHECK(half.max == 99);
}

TEST_CASE("Hounsfield detection", "[volume_stats]") {
  Volume ct;
  ct.allocate({3, 1, 1});
  ct.samples = {-1024, 40, 1500};
  CHECK(computeStatistics(ct).hounsfield);
  ct.samples = {0, 40, 3900};  // HU + 1024 storage: not recognised
  CHECK(!computeStatistics(ct).hounsfield);
  ct.units = "HU";
  CHECK(computeStatistics(ct).hounsfield);
}
