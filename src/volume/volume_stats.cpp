#include "isospline/volume/volume_stats.h"

#include <tbb/blocked_range.h>
#include <tbb/combinable.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <vector>

namespace isospline {

namespace {

// An order-preserving map of finite floats to unsigned integers (IEEE-754 bits, sign folded):
// a < b  <=>  key(a) < key(b), so an order statistic of the keys is one of the values.
uint32_t sortKey(float f) {
  const uint32_t u = std::bit_cast<uint32_t>(f);
  return (u & 0x80000000u) ? ~u : (u | 0x80000000u);
}
float fromSortKey(uint32_t k) { return std::bit_cast<float>((k & 0x80000000u) ? (k & 0x7FFFFFFFu) : ~k); }

constexpr std::size_t kBins = std::size_t(1) << 16;
constexpr std::size_t kGrain = std::size_t(1) << 20;
using Histogram = std::vector<uint64_t>;

// Sums per-thread histograms (`count` of them, kBins each, back to back).
std::vector<Histogram> combined(tbb::combinable<std::vector<uint64_t>>& local, std::size_t count) {
  std::vector<Histogram> total(count, Histogram(kBins, 0));
  local.combine_each([&](const std::vector<uint64_t>& h) {
    for (std::size_t c = 0; c < count; ++c)
      for (std::size_t b = 0; b < kBins; ++b) total[c][b] += h[c * kBins + b];
  });
  return total;
}

// The bin holding rank `rank` (0-based) of a histogram, and the rank within that bin.
std::pair<uint32_t, uint64_t> binOfRank(const Histogram& h, uint64_t rank) {
  for (std::size_t b = 0; b < kBins; ++b) {
    if (rank < h[b]) return {uint32_t(b), rank};
    rank -= h[b];
  }
  return {uint32_t(kBins - 1), 0};  // not reached for rank < count
}

// The order statistics at `ranks` (each < values.size()), exactly, by a radix select in two
// parallel passes over the samples and no copy of them: a histogram of the keys' high 16 bits
// finds each rank's high half, then one histogram of the low 16 bits per distinct high half
// found (all in the second pass) finds the rest.
std::vector<float> orderStatistics(std::span<const float> values, const std::vector<uint64_t>& ranks) {
  tbb::combinable<std::vector<uint64_t>> highLocal([] { return std::vector<uint64_t>(kBins, 0); });
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, values.size(), kGrain), [&](const tbb::blocked_range<std::size_t>& r) {
    std::vector<uint64_t>& h = highLocal.local();
    for (std::size_t i = r.begin(); i != r.end(); ++i) ++h[sortKey(values[i]) >> 16];
  });
  const Histogram high = combined(highLocal, 1)[0];

  std::vector<uint32_t> bins;  // the distinct high halves the ranks fall in
  std::vector<std::pair<std::size_t, uint64_t>> where(ranks.size());  // per rank: index in bins, rank within
  for (std::size_t q = 0; q < ranks.size(); ++q) {
    const auto [bin, within] = binOfRank(high, ranks[q]);
    auto it = std::find(bins.begin(), bins.end(), bin);
    if (it == bins.end()) it = bins.insert(bins.end(), bin);
    where[q] = {std::size_t(it - bins.begin()), within};
  }
  tbb::combinable<std::vector<uint64_t>> lowLocal([&] { return std::vector<uint64_t>(bins.size() * kBins, 0); });
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, values.size(), kGrain), [&](const tbb::blocked_range<std::size_t>& r) {
    std::vector<uint64_t>& h = lowLocal.local();
    for (std::size_t i = r.begin(); i != r.end(); ++i) {
      const uint32_t key = sortKey(values[i]);
      for (std::size_t b = 0; b < bins.size(); ++b)
        if ((key >> 16) == bins[b]) {
          ++h[b * kBins + (key & 0xFFFFu)];
          break;
        }
    }
  });
  const std::vector<Histogram> low = combined(lowLocal, bins.size());
  std::vector<float> out(ranks.size());
  for (std::size_t q = 0; q < ranks.size(); ++q) {
    const auto [b, within] = where[q];
    out[q] = fromSortKey((bins[b] << 16) | binOfRank(low[b], within).first);
  }
  return out;
}

}  // namespace

VolumeStatistics computeStatistics(const Volume& v) {
  VolumeStatistics s;
  const std::span<const float> samples = v.values();
  if (samples.empty()) return s;
  // The minimum and maximum are order statistics 0 and n - 1; percentile p sits at rank
  // p/100 (n-1), between order statistics `below` and `below + 1`.
  const uint64_t n = samples.size();
  const std::array<double, 3> percents{1, 50, 99};
  std::vector<uint64_t> ranks;
  for (double p : percents) {
    const auto below = uint64_t(std::floor(p / 100.0 * double(n - 1)));
    ranks.push_back(below);
    ranks.push_back(std::min(below + 1, n - 1));
  }
  ranks.push_back(0);
  ranks.push_back(n - 1);
  const std::vector<float> order = orderStatistics(samples, ranks);
  s.min = order[6];
  s.max = order[7];
  double* out[3] = {&s.p1, &s.p50, &s.p99};
  for (std::size_t q = 0; q < percents.size(); ++q) {
    const double rank = percents[q] / 100.0 * double(n - 1);
    const double a = order[2 * q], b = order[2 * q + 1];
    *out[q] = a + (rank - std::floor(rank)) * (b - a);
  }
  s.hounsfield = v.units == "HU" || (s.min >= -3100 && s.min <= -900 && s.max >= 200);
  return s;
}

}  // namespace isospline
