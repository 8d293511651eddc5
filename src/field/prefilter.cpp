#include "isospline/field/prefilter.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

#include "isospline/core/cpu_features.h"

namespace isospline {
namespace {

constexpr double kPole = kBSpline3Pole;
// |z|^kHorizon < 1e-16: beyond this many terms the initial-condition sums are exact in double.
constexpr int64_t kHorizon = 28;
// The y and z passes filter this many x-adjacent lines together: each step of the recursion
// then reads and writes kLanes contiguous floats (four cache lines) instead of one strided value.
constexpr int kLanes = 64;

// Unser et al. 1991 / Thevenaz et al. 2000, on L interleaved lines (lane l of row k):
//   causal      c+[k] = s[k] + z c+[k-1]
//   anticausal  c-[k] = z (c-[k+1] - c+[k])
//   output      c[k] = 6 c-[k].
// The two initial values, shared by the in-place and the strided filter below.

// Causal initial value c+[0] = sum_{k >= 0} z^k s[-k] over the boundary's extension, whose
// period is 2n - 2 (mirror) or n (periodic); `row(k)` points to row k's L samples (float or
// double).
template <int L, class RowOf>
[[gnu::always_inline]] inline void causalInitial(const RowOf& row, int64_t n, Boundary boundary, double* first) {
  const double z = kPole;
  const int64_t period = boundary == Boundary::Mirror ? 2 * n - 2 : n;
  const bool exact = period <= kHorizon;
  const int64_t terms = exact ? period : kHorizon;
  std::array<double, L> acc;
  acc.fill(0.0);
  double zk = 1.0;
  for (int64_t k = 0; k < terms; ++k) {
    const auto* values = row(foldIndex(-k, n, boundary));
    for (int l = 0; l < L; ++l) acc[l] += zk * double(values[l]);
    zk *= z;
  }
  // A short line: the infinite sum is the geometric series over whole periods.
  const double scale = exact ? 1.0 / (1.0 - std::pow(z, double(period))) : 1.0;
  for (int l = 0; l < L; ++l) first[l] = acc[l] * scale;
}

// Anticausal initial value c-[n-1] from the causal pass in buf (row k at buf + k * L).
template <int L>
[[gnu::always_inline]] inline void anticausalInitial(const double* buf, int64_t n, Boundary boundary, double* last) {
  const double z = kPole;
  std::array<double, L> acc;
  if (boundary == Boundary::Mirror) {
    // Exact for the whole-sample symmetric extension: c-[n-1] = z/(z^2-1) (c+[n-1] + z c+[n-2]).
    const double* end = buf + (n - 1) * L;
    const double* before = end - L;
    const double f = z / (z * z - 1.0);
    for (int l = 0; l < L; ++l) acc[l] = f * (end[l] + z * before[l]);
  } else {
    // Periodic: c-[n-1] = -z sum_{j >= 0} z^j c+[(n - 1 + j) mod n].
    const bool exact = n <= kHorizon;
    const int64_t terms = exact ? n : kHorizon;
    acc.fill(0.0);
    double zj = 1.0;
    for (int64_t j = 0; j < terms; ++j) {
      const double* row = buf + foldIndex(n - 1 + j, n, boundary) * L;
      for (int l = 0; l < L; ++l) acc[l] += zj * row[l];
      zj *= z;
    }
    const double scale = -z / (exact ? 1.0 - std::pow(z, double(n)) : 1.0);
    for (int l = 0; l < L; ++l) acc[l] *= scale;
  }
  for (int l = 0; l < L; ++l) last[l] = acc[l];
}

// Filters L interleaved lines in place: value k of lane l is buf[k * L + l], n >= 2; without
// the final gain (filterLanes multiplies by it).
template <int L>
[[gnu::always_inline]] inline void filterLanesUnscaled(double* buf, int64_t n, Boundary boundary) {
  const double z = kPole;
  causalInitial<L>([&](int64_t k) { return buf + k * L; }, n, boundary, buf);
  for (int64_t k = 1; k < n; ++k) {
    double* row = buf + k * L;
    const double* prev = row - L;
    for (int l = 0; l < L; ++l) row[l] += z * prev[l];
  }
  anticausalInitial<L>(buf, n, boundary, buf + (n - 1) * L);
  for (int64_t k = n - 2; k >= 0; --k) {
    double* row = buf + k * L;
    const double* next = row + L;
    for (int l = 0; l < L; ++l) row[l] = z * (next[l] - row[l]);
  }
}

// Filters L interleaved lines in place: value k of lane l is buf[k * L + l], n >= 2.
template <int L>
void filterLanes(double* buf, int64_t n, Boundary boundary) {
  filterLanesUnscaled<L>(buf, n, boundary);
  for (int64_t k = 0; k < n * L; ++k) buf[k] *= kBSpline3Gain;
}

// The strided passes step from one row of lanes to the next by a whole row or slice of the grid
// (2 KiB or 1 MiB apart): a new page each step, which the hardware prefetchers do not follow, so
// the rows kPrefetchRows ahead are requested in software.
constexpr int64_t kPrefetchRows = 8;
template <int L>
[[gnu::always_inline]] inline void prefetchLanes(const float* row, bool forWrite) {
  constexpr int kLine = 64 / int(sizeof(float));
  for (int l = 0; l < L; l += kLine) {
    if (forWrite) __builtin_prefetch(row + l, 1);
    else __builtin_prefetch(row + l, 0);
  }
}

// filterLanes on L lines of floats held `lineStride` apart in memory (row k's L values at
// data + k * lineStride), in place, without copying them into buf and back: the causal pass reads
// the samples from data, the anticausal pass writes the coefficients there. buf (n * L doubles)
// holds the causal pass. The same operations on the same values as copy + filterLanes + copy
// back, in the same order, so the same bits (tests/field/prefilter_test.cpp).
template <int L>
[[gnu::always_inline]] inline void filterStridedLanes(float* data, int64_t lineStride, int64_t n, Boundary boundary,
                                                      double* buf) {
  const double z = kPole;
  causalInitial<L>([&](int64_t k) { return data + k * lineStride; }, n, boundary, buf);
  for (int64_t k = 1; k < n; ++k) {
    const float* in = data + k * lineStride;
    if (k + kPrefetchRows < n) prefetchLanes<L>(in + kPrefetchRows * lineStride, false);
    double* row = buf + k * L;
    const double* prev = row - L;
    for (int l = 0; l < L; ++l) row[l] = double(in[l]) + z * prev[l];
  }
  double* last = buf + (n - 1) * L;
  anticausalInitial<L>(buf, n, boundary, last);
  float* out = data + (n - 1) * lineStride;
  for (int l = 0; l < L; ++l) out[l] = static_cast<float>(last[l] * kBSpline3Gain);
  for (int64_t k = n - 2; k >= 0; --k) {
    double* row = buf + k * L;
    const double* next = row + L;
    out = data + k * lineStride;
    if (k >= kPrefetchRows) prefetchLanes<L>(out - kPrefetchRows * lineStride, true);
    for (int l = 0; l < L; ++l) {
      row[l] = z * (next[l] - row[l]);
      out[l] = static_cast<float>(row[l] * kBSpline3Gain);
    }
  }
}

// The two functions below, with filterLanes inlined into them, are also compiled for AVX2 and
// chosen at load time (GCC function multiversioning, an ifunc): their loops run over independent
// lanes, so 4 doubles per instruction instead of SSE2's 2 change no sum's order, and "avx2" does
// not enable FMA, so no multiply-add is fused: the coefficients are the same bits on any x86-64
// (tests/field/prefilter_test.cpp compares them with the line filter).
#define ISOSPLINE_PREFILTER_CLONES __attribute__((target_clones("avx2", "default")))

// Copies `lanes` (<= kLanes) x-adjacent lines of n values, `lineStride` apart, into buf's lanes
// (value k of lane l at buf[k * kLanes + l]; unused lanes 0), filters them, and writes them back.
ISOSPLINE_PREFILTER_CLONES void filterBlock(float* base, int lanes, int64_t n, int64_t lineStride, Boundary boundary, double* buf) {
  if (lanes == kLanes) {  // a whole block: filtered where it lies
    filterStridedLanes<kLanes>(base, lineStride, n, boundary, buf);
    return;
  }
  for (int64_t k = 0; k < n; ++k) {
    const float* src = base + k * lineStride;
    double* dst = buf + k * kLanes;
    for (int l = 0; l < lanes; ++l) dst[l] = src[l];
    for (int l = lanes; l < kLanes; ++l) dst[l] = 0.0;
  }
  filterLanes<kLanes>(buf, n, boundary);
  for (int64_t k = 0; k < n; ++k) {
    float* dst = base + k * lineStride;
    const double* src = buf + k * kLanes;
    for (int l = 0; l < lanes; ++l) dst[l] = static_cast<float>(src[l]);
  }
}

// Filters the lines along one of the strided axes (y or z) in blocks of kLanes x-adjacent lines.
// `lineStride` steps along the filtered axis, `outerStride` along the remaining axis.
void filterStridedAxis(float* data, int64_t nx, int64_t n, int64_t lineStride, int64_t outer,
                       int64_t outerStride, Boundary boundary) {
  const int64_t blocks = (nx + kLanes - 1) / kLanes;
  tbb::parallel_for(tbb::blocked_range<int64_t>(0, outer * blocks),
                    [&](const tbb::blocked_range<int64_t>& range) {
                      std::vector<double> buf(static_cast<std::size_t>(n * kLanes));
                      for (int64_t task = range.begin(); task != range.end(); ++task) {
                        const int64_t o = task / blocks;
                        const int64_t x0 = (task % blocks) * kLanes;
                        const int lanes = static_cast<int>(std::min<int64_t>(kLanes, nx - x0));
                        filterBlock(data + o * outerStride + x0, lanes, n, lineStride, boundary, buf.data());
                      }
                    });
}

// The x rows of one z slice are filtered kRowLanes at a time, interleaved (value i of row l at
// buf[i * kRowLanes + l]): the recursion of one row is a chain of dependent multiply-adds, so
// filtering rows side by side lets the CPU overlap (and vectorise) the chains. 16 rows are four
// AVX2 vectors a step, enough to cover the latency of a multiply and an add (8 were 3% slower
// on the large CT's prefilter once the rows went in and out by transposes).
constexpr int kRowLanes = 16;

#if defined(__x86_64__) || defined(__i386__)
#define ISOSPLINE_PREFILTER_AVX2_ROWS 1
// rows[i * kRowLanes + l] = double(in[l][i]), i < nx: the rows interleaved by 4x4 transposes of
// their converted floats (the conversion is exact), instead of one strided store per value.
[[gnu::target("avx2")]] inline void interleaveRows(const float* const in[kRowLanes], int64_t nx, double* rows) {
  int64_t i = 0;
  for (; i + 4 <= nx; i += 4)
    for (int h = 0; h < kRowLanes / 4; ++h) {
      const __m256d a = _mm256_cvtps_pd(_mm_loadu_ps(in[4 * h] + i)), b = _mm256_cvtps_pd(_mm_loadu_ps(in[4 * h + 1] + i));
      const __m256d c = _mm256_cvtps_pd(_mm_loadu_ps(in[4 * h + 2] + i)), d = _mm256_cvtps_pd(_mm_loadu_ps(in[4 * h + 3] + i));
      const __m256d ab02 = _mm256_unpacklo_pd(a, b), ab13 = _mm256_unpackhi_pd(a, b);
      const __m256d cd02 = _mm256_unpacklo_pd(c, d), cd13 = _mm256_unpackhi_pd(c, d);
      double* out = rows + i * kRowLanes + 4 * h;
      _mm256_storeu_pd(out, _mm256_permute2f128_pd(ab02, cd02, 0x20));
      _mm256_storeu_pd(out + kRowLanes, _mm256_permute2f128_pd(ab13, cd13, 0x20));
      _mm256_storeu_pd(out + 2 * kRowLanes, _mm256_permute2f128_pd(ab02, cd02, 0x31));
      _mm256_storeu_pd(out + 3 * kRowLanes, _mm256_permute2f128_pd(ab13, cd13, 0x31));
    }
  for (; i < nx; ++i)
    for (int l = 0; l < kRowLanes; ++l) rows[i * kRowLanes + l] = in[l][i];
}

// out[l][i] = float(rows[i * kRowLanes + l] * gain), i < nx: the inverse transposes, with filterLanes's
// final multiplication by the gain (the same product, rounded to float as a cast rounds).
[[gnu::target("avx2")]] inline void deinterleaveRows(const double* rows, int64_t nx, float* const out[kRowLanes]) {
  const __m256d gain = _mm256_set1_pd(kBSpline3Gain);
  int64_t i = 0;
  for (; i + 4 <= nx; i += 4)
    for (int h = 0; h < kRowLanes / 4; ++h) {
      const double* in = rows + i * kRowLanes + 4 * h;
      const __m256d e0 = _mm256_mul_pd(_mm256_loadu_pd(in), gain);
      const __m256d e1 = _mm256_mul_pd(_mm256_loadu_pd(in + kRowLanes), gain);
      const __m256d e2 = _mm256_mul_pd(_mm256_loadu_pd(in + 2 * kRowLanes), gain);
      const __m256d e3 = _mm256_mul_pd(_mm256_loadu_pd(in + 3 * kRowLanes), gain);
      const __m256d l02 = _mm256_unpacklo_pd(e0, e1), l13 = _mm256_unpackhi_pd(e0, e1);
      const __m256d m02 = _mm256_unpacklo_pd(e2, e3), m13 = _mm256_unpackhi_pd(e2, e3);
      _mm_storeu_ps(out[4 * h] + i, _mm256_cvtpd_ps(_mm256_permute2f128_pd(l02, m02, 0x20)));
      _mm_storeu_ps(out[4 * h + 1] + i, _mm256_cvtpd_ps(_mm256_permute2f128_pd(l13, m13, 0x20)));
      _mm_storeu_ps(out[4 * h + 2] + i, _mm256_cvtpd_ps(_mm256_permute2f128_pd(l02, m02, 0x31)));
      _mm_storeu_ps(out[4 * h + 3] + i, _mm256_cvtpd_ps(_mm256_permute2f128_pd(l13, m13, 0x31)));
    }
  for (; i < nx; ++i)
    for (int l = 0; l < kRowLanes; ++l) out[l][i] = static_cast<float>(rows[i * kRowLanes + l] * kBSpline3Gain);
}
#endif

// The x pass and then the y pass of one z slice, while the slice is in cache (a 512 x 512 slice
// of floats is 1 MiB): one pass over the volume's memory fewer than filtering all of it along x,
// then all of it along y. `source` is the slice's samples (rows sourceYStride apart), `slice` its
// coefficients (rows yStride apart). Each row's and column's arithmetic is that of filterLanes on
// that line alone, so the result does not depend on the grouping. kAvx2: whole groups of rows
// go in and out of the interleaved buffer by AVX2 transposes (the same values).
template <bool kAvx2>
[[gnu::always_inline]] inline void filterSliceXYBody(const float* source, int64_t sourceYStride, float* slice,
                                                     int64_t yStride, int64_t nx, int64_t ny, Boundary boundary,
                                                     std::vector<double>& rows, std::vector<double>& columns) {
  for (int64_t j0 = 0; j0 < ny; j0 += kRowLanes) {
    const int lanes = static_cast<int>(std::min<int64_t>(kRowLanes, ny - j0));
#ifdef ISOSPLINE_PREFILTER_AVX2_ROWS
    if (kAvx2 && lanes == kRowLanes && nx >= 2) {
      const float* in[kRowLanes];
      float* out[kRowLanes];
      for (int l = 0; l < kRowLanes; ++l) in[l] = source + (j0 + l) * sourceYStride, out[l] = slice + (j0 + l) * yStride;
      interleaveRows(in, nx, rows.data());
      filterLanesUnscaled<kRowLanes>(rows.data(), nx, boundary);
      deinterleaveRows(rows.data(), nx, out);
      continue;
    }
#endif
    for (int l = 0; l < kRowLanes; ++l) {
      const float* in = source + (j0 + std::min(l, lanes - 1)) * sourceYStride;
      for (int64_t i = 0; i < nx; ++i) rows[i * kRowLanes + l] = l < lanes ? in[i] : 0.0;
    }
    if (nx >= 2) filterLanes<kRowLanes>(rows.data(), nx, boundary);
    for (int l = 0; l < lanes; ++l) {
      float* out = slice + (j0 + l) * yStride;
      for (int64_t i = 0; i < nx; ++i) out[i] = static_cast<float>(rows[i * kRowLanes + l]);
    }
  }
  if (ny < 2) return;
  for (int64_t x0 = 0; x0 < nx; x0 += kLanes)
    filterBlock(slice + x0, static_cast<int>(std::min<int64_t>(kLanes, nx - x0)), ny, yStride, boundary, columns.data());
}

// The body for the x86-64 baseline and for AVX2 ("avx2" enables no FMA: the same bits), chosen
// at start-up.
void filterSliceXYBaseline(const float* source, int64_t sourceYStride, float* slice, int64_t yStride, int64_t nx,
                           int64_t ny, Boundary boundary, std::vector<double>& rows, std::vector<double>& columns) {
  filterSliceXYBody<false>(source, sourceYStride, slice, yStride, nx, ny, boundary, rows, columns);
}
#ifdef ISOSPLINE_PREFILTER_AVX2_ROWS
[[gnu::target("avx2")]] void filterSliceXYAvx2(const float* source, int64_t sourceYStride, float* slice,
                                               int64_t yStride, int64_t nx, int64_t ny, Boundary boundary,
                                               std::vector<double>& rows, std::vector<double>& columns) {
  filterSliceXYBody<true>(source, sourceYStride, slice, yStride, nx, ny, boundary, rows, columns);
}
#endif
void filterSliceXY(const float* source, int64_t sourceYStride, float* slice, int64_t yStride, int64_t nx, int64_t ny,
                   Boundary boundary, std::vector<double>& rows, std::vector<double>& columns) {
#ifdef ISOSPLINE_PREFILTER_AVX2_ROWS
  static const bool avx2 = cpuHasAvx2();
  if (avx2) return filterSliceXYAvx2(source, sourceYStride, slice, yStride, nx, ny, boundary, rows, columns);
#endif
  filterSliceXYBaseline(source, sourceYStride, slice, yStride, nx, ny, boundary, rows, columns);
}

}  // namespace

void prefilterLine(double* line, int64_t n, Boundary boundary) {
  if (n < 2) return;  // a single sample is its own coefficient under either extension
  filterLanes<1>(line, n, boundary);
}

void prefilterGrid(float* data, const Dims& dims, int64_t yStride, int64_t zStride,
                   Boundary boundary) {
  prefilterGridFrom(data, yStride, zStride, data, dims, yStride, zStride, boundary);
}

namespace {

// The x and y passes slice by slice, from the source slice `sourceOf(k, scratch)` returns (with
// `yStride` between its rows), writing the coefficients (a copy along an axis with fewer than 2
// samples), then the z pass over the whole grid.
template <class SourceOf>
void prefilterSlicesThenZ(const SourceOf& sourceOf, int64_t sourceYStride, float* data, const Dims& dims,
                          int64_t yStride, int64_t zStride, Boundary boundary,
                          const std::function<void(int64_t k)>& sourceSliceDone) {
  const int64_t nx = dims[0], ny = dims[1], nz = dims[2];
  if (nx <= 0 || ny <= 0 || nz <= 0) return;
  tbb::parallel_for(tbb::blocked_range<int64_t>(0, nz), [&](const tbb::blocked_range<int64_t>& range) {
    std::vector<double> rows(static_cast<std::size_t>(nx * kRowLanes));
    std::vector<double> columns(static_cast<std::size_t>(ny * kLanes));
    std::vector<float> scratch;
    for (int64_t k = range.begin(); k != range.end(); ++k) {
      filterSliceXY(sourceOf(k, scratch), sourceYStride, data + k * zStride, yStride, nx, ny, boundary, rows,
                    columns);
      if (sourceSliceDone) sourceSliceDone(k);
    }
  });
  if (nz >= 2) filterStridedAxis(data, nx, nz, zStride, ny, yStride, boundary);
}

}  // namespace

void prefilterGridFrom(const float* source, int64_t sourceYStride, int64_t sourceZStride, float* data,
                       const Dims& dims, int64_t yStride, int64_t zStride, Boundary boundary,
                       const std::function<void(int64_t k)>& sourceSliceDone) {
  prefilterSlicesThenZ([&](int64_t k, std::vector<float>&) { return source + k * sourceZStride; }, sourceYStride,
                       data, dims, yStride, zStride, boundary, sourceSliceDone);
}

void prefilterGridFromSlices(const SliceSource& readSlice, float* data, const Dims& dims, int64_t yStride,
                             int64_t zStride, Boundary boundary) {
  const std::size_t sliceSamples = static_cast<std::size_t>(std::max<int64_t>(dims[0] * dims[1], 0));
  prefilterSlicesThenZ(
      [&](int64_t k, std::vector<float>& scratch) {
        scratch.resize(sliceSamples);
        readSlice(k, scratch.data());
        return static_cast<const float*>(scratch.data());
      },
      dims[0], data, dims, yStride, zStride, boundary, {});
}

}  // namespace isospline
