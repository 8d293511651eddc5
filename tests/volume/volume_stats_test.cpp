#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <vector>
#include <random>

#include "isospline/volume/nrrd.h"
#include "isospline/volume/volume_io.h"
#include "isospline/volume/volume_region.h"
#include "isospline/volume/volume_stats.h"
#include "support/temp_dir.h"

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
  CHECK(!s.hounsfield);
}

TEST_CASE("percentiles are exact for volumes of every size and sign", "[volume_stats]") {
  // 3 M samples (several parallel blocks), negative and positive, many ties, a few extremes:
  // compared with a sort (numpy's rule: rank p/100 (n-1), linear between order statistics).
  Volume v;
  v.allocate({200, 150, 100});
  std::mt19937 rng(11);
  std::normal_distribution<float> normal(-200.0f, 350.0f);
  for (float& x : v.samples) x = std::round(normal(rng) * 4.0f) / 4.0f;  // quarter steps: ties
  v.samples[17] = -3.5e30f;
  v.samples[123456] = 1e-30f;
  v.samples[999] = -0.0f;
  std::vector<float> sorted(v.samples.begin(), v.samples.end());
  std::sort(sorted.begin(), sorted.end());
  auto numpy = [&](double p) {
    const double rank = p / 100.0 * double(sorted.size() - 1);
    const auto below = std::size_t(std::floor(rank));
    const double a = sorted[below], b = sorted[std::min(below + 1, sorted.size() - 1)];
    return a + (rank - double(below)) * (b - a);
  };
  const VolumeStatistics s = computeStatistics(v);
  CHECK(s.min == sorted.front());
  CHECK(s.max == sorted.back());
  CHECK(s.p1 == numpy(1));
  CHECK(s.p50 == numpy(50));
  CHECK(s.p99 == numpy(99));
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

TEST_CASE("statistics read slice by slice are those of the whole volume", "[volume_stats]") {
  // Many ties in few high halves (int16, like a CT) and spread floats with extremes; the slice
  // reader runs both passes of the radix select over the file, the whole path over memory.
  TempDir dir;
  std::mt19937 rng(5);
  Volume ct;
  ct.allocate({61, 47, 33});
  ct.sourceType = VoxelType::Int16;
  std::normal_distribution<float> hu(-300.0f, 500.0f);
  for (float& x : ct.samples) x = std::clamp(std::round(hu(rng)), -1024.0f, 3071.0f);
  Volume floats;
  floats.allocate({17, 29, 40});
  std::uniform_real_distribution<float> spread(-1e3f, 1e3f);
  for (float& x : floats.samples) x = spread(rng) * std::pow(10.0f, float(int(rng() % 7)) - 3);
  floats.samples[5] = -3e38f;
  floats.samples[77] = 1e-38f;
  for (const auto& [name, volume] : {std::pair{"ct.nrrd", &ct}, std::pair{"floats.nhdr", &floats}}) {
    INFO(name);
    const std::string path = dir.file(name);
    writeNrrd(*volume, path, false);
    const auto layout = readVolumeLayout(path, {});
    REQUIRE(layout);
    const VolumeSliceReader reader(*layout);
    const VolumeStatistics sliced = computeStatistics(reader), whole = computeStatistics(loadVolume(path));
    CHECK(sliced.min == whole.min);
    CHECK(sliced.max == whole.max);
    CHECK(sliced.p1 == whole.p1);
    CHECK(sliced.p50 == whole.p50);
    CHECK(sliced.p99 == whole.p99);
    CHECK(sliced.hounsfield == whole.hounsfield);
    CHECK(reader.nonfiniteSamples() == 0);
    // And both are the order statistics of a sort.
    std::vector<float> sorted(volume->samples.begin(), volume->samples.end());
    std::sort(sorted.begin(), sorted.end());
    CHECK(whole.min == sorted.front());
    CHECK(whole.max == sorted.back());
    const double rank = 0.5 * double(sorted.size() - 1);
    const auto below = std::size_t(rank);
    CHECK(whole.p50 == sorted[below] + (rank - double(below)) * (sorted[below + 1] - sorted[below]));
  }
}

}  // namespace isospline::test
