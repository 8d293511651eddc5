#include "isospline/volume/volume_stats.h"

#include <algorithm>
#include <cmath>
#include <vector>

namespace isospline {

VolumeStatistics computeStatistics(const Volume& v, std::size_t maxExact) {
  VolumeStatistics s;
  const std::span<const float> samples = v.values();
  if (samples.empty()) return s;
  const auto [lo, hi] = v.valueRange();
  s.min = lo;
  s.max = hi;
  std::vector<float> values;
  const std::size_t n = samples.size();
  if (n <= maxExact) {
    values.assign(samples.begin(), samples.end());
  } else {
    const std::size_t stride = (n + maxExact - 1) / maxExact;
    values.reserve(n / stride + 1);
    for (std::size_t i = 0; i < n; i += stride) values.push_back(samples[i]);
    s.sampled = true;
  }
  auto percentile = [&](double p) {
    const double rank = p / 100.0 * double(values.size() - 1);
    const auto below = static_cast<std::size_t>(std::floor(rank));
    std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(below), values.end());
    const double a = values[below];
    if (below + 1 >= values.size()) return a;
    // After nth_element everything right of `below` is >= a: its minimum is the next order statistic.
    const double b = *std::min_element(values.begin() + static_cast<std::ptrdiff_t>(below) + 1, values.end());
    return a + (rank - double(below)) * (b - a);
  };
  s.p1 = percentile(1);
  s.p50 = percentile(50);
  s.p99 = percentile(99);
  s.hounsfield = v.units == "HU" || (s.min >= -3100 && s.min <= -900 && s.max >= 200);
  return s;
}

}  // namespace isospline
