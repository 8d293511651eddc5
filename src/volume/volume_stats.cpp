#include "isospline/volume/volume_stats.h"

#include <tbb/blocked_range.h>
#include <tbb/combinable.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <span>
#include <vector>

#include "isospline/volume/volume_io.h"
#include "isospline/volume/volume_region.h"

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

// The order statistics at `ranks` (each < the number of values), exactly, by a radix select in
// two parallel passes over the values and no copy of them: a histogram of the keys' high 16 bits
// finds each rank's high half, then one histogram of the low 16 bits per distinct high half
// found (all in the second pass) finds the rest. `forEachChunk(f)` calls f(std::span<const
// float>) on parts of the values that together hold each value once, from any thread.
template <class ForEachChunk>
std::vector<float> orderStatistics(const ForEachChunk& forEachChunk, const std::vector<uint64_t>& ranks) {
  // Four interleaved histograms per thread: CT samples fall in a handful of high halves, and
  // consecutive increments of one counter would wait on each other through memory.
  constexpr std::size_t kWays = 4;
  tbb::combinable<std::vector<uint64_t>> highLocal([] { return std::vector<uint64_t>(kWays * kBins, 0); });
  forEachChunk([&](std::span<const float> values) {
    std::vector<uint64_t>& h = highLocal.local();
    for (std::size_t i = 0; i < values.size(); ++i) ++h[(i % kWays) * kBins + (sortKey(values[i]) >> 16)];
  });
  const std::vector<Histogram> ways = combined(highLocal, kWays);
  Histogram high(kBins, 0);
  for (const Histogram& way : ways)
    for (std::size_t b = 0; b < kBins; ++b) high[b] += way[b];

  std::vector<uint32_t> bins;  // the distinct high halves the ranks fall in
  std::vector<std::pair<std::size_t, uint64_t>> where(ranks.size());  // per rank: index in bins, rank within
  for (std::size_t q = 0; q < ranks.size(); ++q) {
    const auto [bin, within] = binOfRank(high, ranks[q]);
    auto it = std::find(bins.begin(), bins.end(), bin);
    if (it == bins.end()) it = bins.insert(bins.end(), bin);
    where[q] = {std::size_t(it - bins.begin()), within};
  }
  // Per high half, its index in bins (or -1): one lookup per value instead of a search.
  std::vector<int8_t> slotOfHigh(kBins, -1);
  for (std::size_t b = 0; b < bins.size(); ++b) slotOfHigh[bins[b]] = int8_t(b);
  tbb::combinable<std::vector<uint64_t>> lowLocal([&] { return std::vector<uint64_t>(bins.size() * kBins, 0); });
  forEachChunk([&](std::span<const float> values) {
    std::vector<uint64_t>& h = lowLocal.local();
    for (float v : values) {
      const uint32_t key = sortKey(v);
      const int slot = slotOfHigh[key >> 16];
      if (slot >= 0) ++h[std::size_t(slot) * kBins + (key & 0xFFFFu)];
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

// The statistics of n values (orderStatistics' forEachChunk) with the volume's units.
template <class ForEachChunk>
VolumeStatistics statisticsOf(uint64_t n, const ForEachChunk& forEachChunk, const std::string& units) {
  VolumeStatistics s;
  if (n == 0) return s;
  // The minimum and maximum are order statistics 0 and n - 1; percentile p sits at rank
  // p/100 (n-1), between order statistics `below` and `below + 1`.
  const std::array<double, 3> percents{1, 50, 99};
  std::vector<uint64_t> ranks;
  for (double p : percents) {
    const auto below = uint64_t(std::floor(p / 100.0 * double(n - 1)));
    ranks.push_back(below);
    ranks.push_back(std::min(below + 1, n - 1));
  }
  ranks.push_back(0);
  ranks.push_back(n - 1);
  const std::vector<float> order = orderStatistics(forEachChunk, ranks);
  s.min = order[6];
  s.max = order[7];
  double* out[3] = {&s.p1, &s.p50, &s.p99};
  for (std::size_t q = 0; q < percents.size(); ++q) {
    const double rank = percents[q] / 100.0 * double(n - 1);
    const double a = order[2 * q], b = order[2 * q + 1];
    *out[q] = a + (rank - std::floor(rank)) * (b - a);
  }
  s.hounsfield = units == "HU" || (s.min >= -3100 && s.min <= -900 && s.max >= 200);
  return s;
}

}  // namespace

VolumeStatistics computeStatistics(const Volume& v) {
  const std::span<const float> samples = v.values();
  auto forEachChunk = [&](auto&& f) {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, samples.size(), kGrain), [&](const tbb::blocked_range<std::size_t>& r) {
      f(samples.subspan(r.begin(), r.size()));
    });
  };
  return statisticsOf(samples.size(), forEachChunk, v.units);
}

VolumeStatistics computeStatistics(const VolumeSliceReader& reader) {
  const Volume& header = reader.header();
  const auto sliceValues = std::size_t(header.dims[0] * header.dims[1]);
  tbb::enumerable_thread_specific<std::vector<float>> buffers([&] { return std::vector<float>(sliceValues); });
  auto forEachChunk = [&](auto&& f) {
    tbb::parallel_for(tbb::blocked_range<int64_t>(0, header.dims[2], 1), [&](const tbb::blocked_range<int64_t>& r) {
      std::vector<float>& slice = buffers.local();
      for (int64_t k = r.begin(); k != r.end(); ++k) {
        reader.read(k, slice.data());
        f(std::span<const float>(slice));
      }
    });
  };
  // The first pass has read every sample: refuse non-finite data before the second, naming the
  // file and the count as loadVolume does.
  bool checked = false;
  auto checkedChunks = [&](auto&& f) {
    forEachChunk(f);
    if (!checked)
      if (const int64_t bad = reader.nonfiniteSamples(); bad > 0) throw nonfiniteSamplesError(header.source, bad);
    checked = true;
  };
  return statisticsOf(header.voxelCount(), checkedChunks, header.units);
}

}  // namespace isospline
