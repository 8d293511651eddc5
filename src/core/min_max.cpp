#include "isospline/core/min_max.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <limits>

namespace isospline {

std::pair<float, float> parallelMinMax(std::span<const float> values) {
  using MinMax = std::pair<float, float>;
  return tbb::parallel_reduce(
      tbb::blocked_range<std::size_t>(0, values.size(), std::size_t{1} << 16),
      MinMax{std::numeric_limits<float>::infinity(), -std::numeric_limits<float>::infinity()},
      [&](const tbb::blocked_range<std::size_t>& r, MinMax acc) {
        float lo = acc.first, hi = acc.second;
        for (std::size_t i = r.begin(); i != r.end(); ++i) {
          lo = values[i] < lo ? values[i] : lo;
          hi = values[i] > hi ? values[i] : hi;
        }
        return MinMax{lo, hi};
      },
      [](MinMax a, MinMax b) { return MinMax{std::min(a.first, b.first), std::max(a.second, b.second)}; });
}

}  // namespace isospline
