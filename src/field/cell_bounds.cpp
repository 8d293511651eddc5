#include "isospline/field/cell_bounds.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "isospline/core/error.h"
#include "isospline/field/kernel.h"

namespace isospline {
namespace {

constexpr int kTopStep = 65535;

// Outward rounding of a double bound to float, so the float range still contains it.
float floatBelow(double v) {
  float f = static_cast<float>(v);
  if (double(f) > v) f = std::nextafter(f, -std::numeric_limits<float>::infinity());
  return f;
}
float floatAbove(double v) {
  float f = static_cast<float>(v);
  if (double(f) < v) f = std::nextafter(f, std::numeric_limits<float>::infinity());
  return f;
}

}  // namespace

CellBounds::CellBounds(const SplineField& field) : field_(&field) {
  const Dims& n = field.dims();
  for (int a = 0; a < 3; ++a) cellDims_[a] = std::max<int64_t>(n[a] - 1, 0);
  const uint64_t count = cellCount();
  if (count > std::numeric_limits<uint32_t>::max())
    throw Error(field.volume().source.empty() ? "volume" : field.volume().source,
                "more than 2^32 cells; cell ids are 32-bit");
  ranges_.assign(static_cast<std::size_t>(count), QuantizedRange{0, 0});
  if (count == 0) return;

  // The quantisation grid spans the coefficients' range, which contains every Bezier control
  // point (each one is a convex combination of coefficients). One spare step at the top absorbs
  // the rounding of rangeMin_ + q * rangeStep_.
  const int64_t pad = field.padding();
  using MinMax = std::pair<double, double>;
  const MinMax all = tbb::parallel_reduce(
      tbb::blocked_range<int64_t>(-pad, n[2] + pad), MinMax{HUGE_VAL, -HUGE_VAL},
      [&](const tbb::blocked_range<int64_t>& r, MinMax acc) {
        for (int64_t k = r.begin(); k != r.end(); ++k)
          for (int64_t j = -pad; j < n[1] + pad; ++j)
            for (int64_t i = -pad; i < n[0] + pad; ++i) {
              const double c = field.coefficient(i, j, k);
              acc.first = std::min(acc.first, c);
              acc.second = std::max(acc.second, c);
            }
        return acc;
      },
      [](MinMax a, MinMax b) { return MinMax{std::min(a.first, b.first), std::max(a.second, b.second)}; });
  rangeMin_ = all.first;
  rangeStep_ = all.second > all.first ? (all.second - all.first) / (kTopStep - 1) : 1.0;

  const int64_t cx = cellDims_[0], cy = cellDims_[1];
  const bool cubic = field.reconstruction() != Reconstruction::Trilinear;
  // Quantises one cell's exact [lo, hi] outwards onto the 16-bit grid.
  auto store = [&](int64_t i, int64_t j, int64_t k, double lo, double hi) {
    // (Clamped in double first: fmax(NaN, 0) = 0 keeps the casts defined.)
    const double top = kTopStep;
    int64_t qlo = static_cast<int64_t>(std::fmin(std::fmax(std::floor((lo - rangeMin_) / rangeStep_), 0.0), top));
    int64_t qhi = static_cast<int64_t>(std::fmin(std::fmax(std::ceil((hi - rangeMin_) / rangeStep_), 0.0), top));
    if (!(lo <= hi)) qlo = 0, qhi = kTopStep;  // non-finite data: never skip the cell
    while (qlo > 0 && rangeMin_ + double(qlo) * rangeStep_ > lo) --qlo;
    while (qhi < kTopStep && rangeMin_ + double(qhi) * rangeStep_ < hi) ++qhi;
    ranges_[static_cast<std::size_t>(cellId(i, j, k))] = {static_cast<uint16_t>(qlo), static_cast<uint16_t>(qhi)};
  };

  tbb::parallel_for(tbb::blocked_range<int64_t>(0, cy * cellDims_[2]), [&](const tbb::blocked_range<int64_t>& r) {
    // For one row of cells (j, k): the y-z Bezier conversion of each x column of 4x4
    // coefficients, shared by the four cells whose patches use that column; then per cell the x
    // conversion of 16 segments and the min/max of the 64 control points (the same points as
    // SplineField::cellBezier, in a cheaper order).
    std::vector<double> columns(static_cast<std::size_t>((cx + 3) * 16));
    for (int64_t row = r.begin(); row != r.end(); ++row) {
      const int64_t j = row % cy, k = row / cy;
      if (!cubic) {
        // Degree-elevated trilinear control points are convex combinations of the 8 corners and
        // include them: the range is exactly the corners' range, which is the trilinear
        // coefficientRange (taps i .. i+1).
        for (int64_t i = 0; i < cx; ++i) {
          const ValueRange corners = coefficientRange(i, j, k);
          store(i, j, k, corners.lo, corners.hi);
        }
        continue;
      }
      for (int64_t m = -1; m <= cx + 1; ++m) {
        double yz[4][4];  // [z tap][y Bezier index]
        for (int c = 0; c < 4; ++c) {
          double seg[4];
          for (int b = 0; b < 4; ++b) seg[b] = field.coefficient(m, j - 1 + b, k - 1 + c);
          bsplineSegmentToBezier(seg, yz[c]);
        }
        double* out = columns.data() + (m + 1) * 16;
        for (int b = 0; b < 4; ++b) {
          const double seg[4] = {yz[0][b], yz[1][b], yz[2][b], yz[3][b]};
          double bez[4];
          bsplineSegmentToBezier(seg, bez);
          for (int c = 0; c < 4; ++c) out[b + 4 * c] = bez[c];
        }
      }
      for (int64_t i = 0; i < cx; ++i) {
        // Columns of taps i-1 .. i+2 sit at positions i .. i+3.
        const double* c0 = columns.data() + i * 16;
        double lo[16], hi[16];
        for (int q = 0; q < 16; ++q) {
          const double seg[4] = {c0[q], c0[16 + q], c0[32 + q], c0[48 + q]};
          double b[4];
          bsplineSegmentToBezier(seg, b);
          lo[q] = std::min(std::min(b[0], b[1]), std::min(b[2], b[3]));
          hi[q] = std::max(std::max(b[0], b[1]), std::max(b[2], b[3]));
        }
        double l = lo[0], h = hi[0];
        for (int q = 1; q < 16; ++q) {
          l = std::min(l, lo[q]);
          h = std::max(h, hi[q]);
        }
        store(i, j, k, l, h);
      }
    }
  });
}

ValueRange CellBounds::bezierRange(int64_t i, int64_t j, int64_t k) const {
  const QuantizedRange q = ranges_[static_cast<std::size_t>(cellId(i, j, k))];
  return {floatBelow(rangeMin_ + double(q.lo) * rangeStep_),
          floatAbove(rangeMin_ + double(q.hi) * rangeStep_)};
}

ValueRange CellBounds::coefficientRange(int64_t i, int64_t j, int64_t k) const {
  // The cubic patch on cell i uses taps i-1 .. i+2; trilinear uses i .. i+1.
  const bool cubic = field_->reconstruction() != Reconstruction::Trilinear;
  const int64_t first = cubic ? -1 : 0, last = cubic ? 2 : 1;
  float lo = field_->coefficient(i + first, j + first, k + first), hi = lo;
  for (int64_t c = first; c <= last; ++c)
    for (int64_t b = first; b <= last; ++b)
      for (int64_t a = first; a <= last; ++a) {
        const float v = field_->coefficient(i + a, j + b, k + c);
        lo = std::min(lo, v);
        hi = std::max(hi, v);
      }
  return {lo, hi};
}

std::vector<uint32_t> CellBounds::activeCells(double iso) const {
  std::vector<uint32_t> result;
  if (ranges_.empty() || !std::isfinite(iso)) return result;
  // The stored steps whose float bounds (as bezierRange returns them) admit iso: lo steps
  // 0..maxLo and hi steps minHi..top. Both float bounds are monotone in the step.
  auto loBound = [&](int64_t q) { return double(floatBelow(rangeMin_ + double(q) * rangeStep_)); };
  auto hiBound = [&](int64_t q) { return double(floatAbove(rangeMin_ + double(q) * rangeStep_)); };
  if (loBound(0) > iso || hiBound(kTopStep) < iso) return result;
  int64_t a = 0, b = kTopStep;  // largest q with loBound(q) <= iso
  while (a < b) {
    const int64_t mid = (a + b + 1) / 2;
    if (loBound(mid) <= iso) a = mid; else b = mid - 1;
  }
  const int64_t maxLo = a;
  a = 0, b = kTopStep;  // smallest q with hiBound(q) >= iso
  while (a < b) {
    const int64_t mid = (a + b) / 2;
    if (hiBound(mid) >= iso) b = mid; else a = mid + 1;
  }
  const int64_t minHi = a;

  // Parallel in fixed chunks, each collecting its own ids; concatenated in chunk order, so the
  // result is ascending.
  const std::size_t total = ranges_.size();
  constexpr std::size_t kChunk = std::size_t{1} << 16;
  const std::size_t chunks = (total + kChunk - 1) / kChunk;
  std::vector<std::vector<uint32_t>> parts(chunks);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, chunks), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t c = r.begin(); c != r.end(); ++c) {
      const std::size_t end = std::min(total, (c + 1) * kChunk);
      auto& out = parts[c];
      for (std::size_t id = c * kChunk; id < end; ++id) {
        const QuantizedRange q = ranges_[id];
        if (q.lo <= maxLo && q.hi >= minHi) out.push_back(static_cast<uint32_t>(id));
      }
    }
  });
  std::size_t size = 0;
  for (const auto& p : parts) size += p.size();
  result.reserve(size);
  for (const auto& p : parts) result.insert(result.end(), p.begin(), p.end());
  return result;
}

std::size_t CellBounds::memoryBytes() const { return ranges_.capacity() * sizeof(QuantizedRange); }

}  // namespace isospline
