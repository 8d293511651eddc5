#include <catch2/catch.hpp>

#include <algorithm>
#include <random>

#include "isospline/volume/volume_stats.h"

namespace isospline::test {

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

  // Above maxExact only every stride-th sample enters the percentiles, stride = ceil(n / maxExact).
  // An unshuffled ramp 0..99 with maxExact 30 has stride ceil(100/30) = 4, so the subsample is
  // 0, 4, ..., 96 (25 values, value = 4 * rank). numpy-style ranks p/100 * 24: 0.24, 12, 23.76,
  // giving 0.96, 48 and 95.04 (the exact percentiles would be 0.99, 49.5, 98.01).
  Volume ramp;
  ramp.allocate({10, 10, 1});
  for (int i = 0; i < 100; ++i) ramp.samples[i] = float(i);
  const VolumeStatistics sub = computeStatistics(ramp, 30);
  CHECK(sub.sampled);
  CHECK(sub.min == 0);  // min/max always use every sample: 99 is not in the subsample
  CHECK(sub.max == 99);
  CHECK(sub.p1 == Approx(0.96));
  CHECK(sub.p50 == Approx(48));
  CHECK(sub.p99 == Approx(95.04));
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

}  // namespace isospline::test
