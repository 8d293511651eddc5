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
//
// The recursions run in T: double for prefilterLine, float for the grids (docs/reconstruction.md,
// "Prefilter precision"). The grid's coefficients are stored as float, and in float every step
// does half the work of double (8 lanes per AVX2 instruction instead of 4): the x, y and z passes
// of the large CT took 0.60 s in double. The initial values sum in double in both.

// Causal initial value c+[0] = sum_{k >= 0} z^k s[-k] over the boundary's extension, whose
// period is 2n - 2 (mirror) or n (periodic); `row(k)` points to row k's L samples (float or
// double).
template <int L, class RowOf, class T>
[[gnu::always_inline]] inline void causalInitial(const RowOf& row, int64_t n, Boundary boundary, T* first) {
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
  for (int l = 0; l < L; ++l) first[l] = static_cast<T>(acc[l] * scale);
}

// Anticausal initial value c-[n-1] from the causal pass in buf (row k at buf + k * L).
template <int L, class T>
[[gnu::always_inline]] inline void anticausalInitial(const T* buf, int64_t n, Boundary boundary, T* last) {
  const double z = kPole;
  std::array<double, L> acc;
  if (boundary == Boundary::Mirror) {
    // Exact for the whole-sample symmetric extension: c-[n-1] = z/(z^2-1) (c+[n-1] + z c+[n-2]).
    const T* end = buf + (n - 1) * L;
    const T* before = end - L;
    const double f = z / (z * z - 1.0);
    for (int l = 0; l < L; ++l) acc[l] = f * (double(end[l]) + z * double(before[l]));
  } else {
    // Periodic: c-[n-1] = -z sum_{j >= 0} z^j c+[(n - 1 + j) mod n].
    const bool exact = n <= kHorizon;
    const int64_t terms = exact ? n : kHorizon;
    acc.fill(0.0);
    double zj = 1.0;
    for (int64_t j = 0; j < terms; ++j) {
      const T* row = buf + foldIndex(n - 1 + j, n, boundary) * L;
      for (int l = 0; l < L; ++l) acc[l] += zj * double(row[l]);
      zj *= z;
    }
    const double scale = -z / (exact ? 1.0 - std::pow(z, double(n)) : 1.0);
    for (int l = 0; l < L; ++l) acc[l] *= scale;
  }
  for (int l = 0; l < L; ++l) last[l] = static_cast<T>(acc[l]);
}

// Filters L interleaved lines in place: value k of lane l is buf[k * L + l], n >= 2; without
// the final gain (filterLanes multiplies by it).
template <int L, class T>
[[gnu::always_inline]] inline void filterLanesUnscaled(T* buf, int64_t n, Boundary boundary) {
  const T z = static_cast<T>(kPole);
  causalInitial<L>([&](int64_t k) { return buf + k * L; }, n, boundary, buf);
  for (int64_t k = 1; k < n; ++k) {
    T* row = buf + k * L;
    const T* prev = row - L;
    for (int l = 0; l < L; ++l) row[l] += z * prev[l];
  }
  anticausalInitial<L>(buf, n, boundary, buf + (n - 1) * L);
  for (int64_t k = n - 2; k >= 0; --k) {
    T* row = buf + k * L;
    const T* next = row + L;
    for (int l = 0; l < L; ++l) row[l] = z * (next[l] - row[l]);
  }
}

// Filters L interleaved lines in place: value k of lane l is buf[k * L + l], n >= 2.
template <int L, class T>
void filterLanes(T* buf, int64_t n, Boundary boundary) {
  filterLanesUnscaled<L>(buf, n, boundary);
  const T gain = static_cast<T>(kBSpline3Gain);
  for (int64_t k = 0; k < n * L; ++k) buf[k] *= gain;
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
// the samples from data, the anticausal pass writes the coefficients there. buf (n * L floats)
// holds the causal pass. The same operations on the same values as copy + filterLanes + copy
// back, in the same order, so the same bits (tests/field/prefilter_test.cpp).
template <int L>
[[gnu::always_inline]] inline void filterStridedLanes(float* data, int64_t lineStride, int64_t n, Boundary boundary,
                                                      float* buf) {
  const float z = static_cast<float>(kPole);
  const float gain = static_cast<float>(kBSpline3Gain);
  causalInitial<L>([&](int64_t k) { return data + k * lineStride; }, n, boundary, buf);
  for (int64_t k = 1; k < n; ++k) {
    const float* in = data + k * lineStride;
    if (k + kPrefetchRows < n) prefetchLanes<L>(in + kPrefetchRows * lineStride, false);
    float* row = buf + k * L;
    const float* prev = row - L;
    for (int l = 0; l < L; ++l) row[l] = in[l] + z * prev[l];
  }
  float* last = buf + (n - 1) * L;
  anticausalInitial<L>(buf, n, boundary, last);
  float* out = data + (n - 1) * lineStride;
  for (int l = 0; l < L; ++l) out[l] = last[l] * gain;
  for (int64_t k = n - 2; k >= 0; --k) {
    float* row = buf + k * L;
    const float* next = row + L;
    out = data + k * lineStride;
    if (k >= kPrefetchRows) prefetchLanes<L>(out - kPrefetchRows * lineStride, true);
    for (int l = 0; l < L; ++l) {
      row[l] = z * (next[l] - row[l]);
      out[l] = row[l] * gain;
    }
  }
}

// The two functions below, with filterLanes inlined into them, are also compiled for AVX2 and
// chosen at load time (GCC function multiversioning, an ifunc): their loops run over independent
// lanes, so 8 floats per instruction instead of SSE2's 4 change no sum's order, and "avx2" does
// not enable FMA, so no multiply-add is fused: the coefficients are the same bits on any x86-64
// (tests/field/prefilter_test.cpp compares them with the line filter).
#define ISOSPLINE_PREFILTER_CLONES __attribute__((target_clones("avx2", "default")))

// Copies `lanes` (<= kLanes) x-adjacent lines of n values, `lineStride` apart, into buf's lanes
// (value k of lane l at buf[k * kLanes + l]; unused lanes 0), filters them, and writes them back.
ISOSPLINE_PREFILTER_CLONES void filterBlock(float* base, int lanes, int64_t n, int64_t lineStride, Boundary boundary, float* buf) {
  if (lanes == kLanes) {  // a whole block: filtered where it lies
    filterStridedLanes<kLanes>(base, lineStride, n, boundary, buf);
    return;
  }
  for (int64_t k = 0; k < n; ++k) {
    const float* src = base + k * lineStride;
    float* dst = buf + k * kLanes;
    for (int l = 0; l < lanes; ++l) dst[l] = src[l];
    for (int l = lanes; l < kLanes; ++l) dst[l] = 0.0f;
  }
  filterLanes<kLanes>(buf, n, boundary);
  for (int64_t k = 0; k < n; ++k) {
    float* dst = base + k * lineStride;
    const float* src = buf + k * kLanes;
    for (int l = 0; l < lanes; ++l) dst[l] = src[l];
  }
}

// Filters the lines along one of the strided axes (y or z) in blocks of kLanes x-adjacent lines.
// `lineStride` steps along the filtered axis, `outerStride` along the remaining axis.
void filterStridedAxis(float* data, int64_t nx, int64_t n, int64_t lineStride, int64_t outer,
                       int64_t outerStride, Boundary boundary) {
  const int64_t blocks = (nx + kLanes - 1) / kLanes;
  tbb::parallel_for(tbb::blocked_range<int64_t>(0, outer * blocks),
                    [&](const tbb::blocked_range<int64_t>& range) {
                      std::vector<float> buf(static_cast<std::size_t>(n * kLanes));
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
// filtering rows side by side lets the CPU overlap (and vectorise) the chains. 32 rows are four
// AVX2 vectors a step, enough to cover the latency of a multiply and an add (16 were 10% slower on
// the large CT's prefilter, 64 no faster).
constexpr int kRowLanes = 32;

#if defined(__x86_64__) || defined(__i386__)
#define ISOSPLINE_PREFILTER_AVX2_ROWS 1
// The 8 x 8 transpose of the floats in v: v[c] becomes (v[0][c], ..., v[7][c]).
[[gnu::target("avx2"), gnu::always_inline]] inline void transpose8x8(__m256 v[8]) {
  const __m256 t0 = _mm256_unpacklo_ps(v[0], v[1]), t1 = _mm256_unpackhi_ps(v[0], v[1]);
  const __m256 t2 = _mm256_unpacklo_ps(v[2], v[3]), t3 = _mm256_unpackhi_ps(v[2], v[3]);
  const __m256 t4 = _mm256_unpacklo_ps(v[4], v[5]), t5 = _mm256_unpackhi_ps(v[4], v[5]);
  const __m256 t6 = _mm256_unpacklo_ps(v[6], v[7]), t7 = _mm256_unpackhi_ps(v[6], v[7]);
  const __m256 u0 = _mm256_shuffle_ps(t0, t2, _MM_SHUFFLE(1, 0, 1, 0));
  const __m256 u1 = _mm256_shuffle_ps(t0, t2, _MM_SHUFFLE(3, 2, 3, 2));
  const __m256 u2 = _mm256_shuffle_ps(t1, t3, _MM_SHUFFLE(1, 0, 1, 0));
  const __m256 u3 = _mm256_shuffle_ps(t1, t3, _MM_SHUFFLE(3, 2, 3, 2));
  const __m256 u4 = _mm256_shuffle_ps(t4, t6, _MM_SHUFFLE(1, 0, 1, 0));
  const __m256 u5 = _mm256_shuffle_ps(t4, t6, _MM_SHUFFLE(3, 2, 3, 2));
  const __m256 u6 = _mm256_shuffle_ps(t5, t7, _MM_SHUFFLE(1, 0, 1, 0));
  const __m256 u7 = _mm256_shuffle_ps(t5, t7, _MM_SHUFFLE(3, 2, 3, 2));
  v[0] = _mm256_permute2f128_ps(u0, u4, 0x20);
  v[1] = _mm256_permute2f128_ps(u1, u5, 0x20);
  v[2] = _mm256_permute2f128_ps(u2, u6, 0x20);
  v[3] = _mm256_permute2f128_ps(u3, u7, 0x20);
  v[4] = _mm256_permute2f128_ps(u0, u4, 0x31);
  v[5] = _mm256_permute2f128_ps(u1, u5, 0x31);
  v[6] = _mm256_permute2f128_ps(u2, u6, 0x31);
  v[7] = _mm256_permute2f128_ps(u3, u7, 0x31);
}

// rows[i * kRowLanes + l] = in[l][i], i < nx: the rows interleaved by 8 x 8 transposes instead
// of one strided store per value.
[[gnu::target("avx2")]] inline void interleaveRows(const float* const in[kRowLanes], int64_t nx, float* rows) {
  int64_t i = 0;
  for (; i + 8 <= nx; i += 8)
    for (int h = 0; h < kRowLanes / 8; ++h) {
      __m256 v[8];
      for (int r = 0; r < 8; ++r) v[r] = _mm256_loadu_ps(in[8 * h + r] + i);
      transpose8x8(v);
      for (int c = 0; c < 8; ++c) _mm256_storeu_ps(rows + (i + c) * kRowLanes + 8 * h, v[c]);
    }
  for (; i < nx; ++i)
    for (int l = 0; l < kRowLanes; ++l) rows[i * kRowLanes + l] = in[l][i];
}

// out[l][i] = rows[i * kRowLanes + l] * gain, i < nx: the inverse transposes, with filterLanes's
// final multiplication by the gain (the same float product).
[[gnu::target("avx2")]] inline void deinterleaveRows(const float* rows, int64_t nx, float* const out[kRowLanes]) {
  const float gain = static_cast<float>(kBSpline3Gain);
  const __m256 gains = _mm256_set1_ps(gain);
  int64_t i = 0;
  for (; i + 8 <= nx; i += 8)
    for (int h = 0; h < kRowLanes / 8; ++h) {
      __m256 v[8];
      for (int c = 0; c < 8; ++c) v[c] = _mm256_mul_ps(_mm256_loadu_ps(rows + (i + c) * kRowLanes + 8 * h), gains);
      transpose8x8(v);
      for (int r = 0; r < 8; ++r) _mm256_storeu_ps(out[8 * h + r] + i, v[r]);
    }
  for (; i < nx; ++i)
    for (int l = 0; l < kRowLanes; ++l) out[l][i] = rows[i * kRowLanes + l] * gain;
}
#endif

// Where the x pass of slice k takes its samples from: the samples in memory (row j at
// slice + j * yStride), or a SliceSource that reads kRowLanes rows at a time into `buffer`, so the
// rows come in while the x pass takes them (64 KiB of floats instead of a 1 MiB slice, which with
// the coefficients' slice did not fit in the L2 cache).
struct SourceRows {
  const float* slice = nullptr;
  int64_t yStride = 0;
  const SliceSource* read = nullptr;
  int64_t k = 0;
  float* buffer = nullptr;  // kRowLanes * nx floats
  // Rows j0 .. j0 + count - 1: row j0 at the pointer returned, the next ones stride(nx) apart.
  const float* rows(int64_t j0, int64_t count) const {
    if (!read) return slice + j0 * yStride;
    (*read)(k, j0, count, buffer);
    return buffer;
  }
  int64_t stride(int64_t nx) const { return read ? nx : yStride; }
};

// The x pass and then the y pass of one z slice, while the slice is in cache (a 512 x 512 slice
// of floats is 1 MiB): one pass over the volume's memory fewer than filtering all of it along x,
// then all of it along y. `source` gives the slice's samples, `slice` is its coefficients (rows
// yStride apart). Each row's and column's arithmetic is that of filterLanes on
// that line alone, so the result does not depend on the grouping. kAvx2: whole groups of rows
// go in and out of the interleaved buffer by AVX2 transposes (the same values).
template <bool kAvx2>
[[gnu::always_inline]] inline void filterSliceXYBody(const SourceRows& source, float* slice, int64_t yStride,
                                                     int64_t nx, int64_t ny, Boundary boundary,
                                                     std::vector<float>& rows, std::vector<float>& columns) {
  const int64_t sourceYStride = source.stride(nx);
  for (int64_t j0 = 0; j0 < ny; j0 += kRowLanes) {
    const int lanes = static_cast<int>(std::min<int64_t>(kRowLanes, ny - j0));
    const float* sourceRows = source.rows(j0, lanes);
#ifdef ISOSPLINE_PREFILTER_AVX2_ROWS
    if (kAvx2 && lanes == kRowLanes && nx >= 2) {
      const float* in[kRowLanes];
      float* out[kRowLanes];
      for (int l = 0; l < kRowLanes; ++l) in[l] = sourceRows + l * sourceYStride, out[l] = slice + (j0 + l) * yStride;
      interleaveRows(in, nx, rows.data());
      filterLanesUnscaled<kRowLanes>(rows.data(), nx, boundary);
      deinterleaveRows(rows.data(), nx, out);
      continue;
    }
#endif
    for (int l = 0; l < kRowLanes; ++l) {
      const float* in = sourceRows + std::min(l, lanes - 1) * sourceYStride;
      for (int64_t i = 0; i < nx; ++i) rows[i * kRowLanes + l] = l < lanes ? in[i] : 0.0f;
    }
    if (nx >= 2) filterLanes<kRowLanes>(rows.data(), nx, boundary);
    for (int l = 0; l < lanes; ++l) {
      float* out = slice + (j0 + l) * yStride;
      for (int64_t i = 0; i < nx; ++i) out[i] = rows[i * kRowLanes + l];
    }
  }
  if (ny < 2) return;
  for (int64_t x0 = 0; x0 < nx; x0 += kLanes)
    filterBlock(slice + x0, static_cast<int>(std::min<int64_t>(kLanes, nx - x0)), ny, yStride, boundary, columns.data());
}

// The body for the x86-64 baseline and for AVX2 ("avx2" enables no FMA: the same bits), chosen
// at start-up.
void filterSliceXYBaseline(const SourceRows& source, float* slice, int64_t yStride, int64_t nx, int64_t ny,
                           Boundary boundary, std::vector<float>& rows, std::vector<float>& columns) {
  filterSliceXYBody<false>(source, slice, yStride, nx, ny, boundary, rows, columns);
}
#ifdef ISOSPLINE_PREFILTER_AVX2_ROWS
[[gnu::target("avx2")]] void filterSliceXYAvx2(const SourceRows& source, float* slice, int64_t yStride, int64_t nx,
                                               int64_t ny, Boundary boundary, std::vector<float>& rows,
                                               std::vector<float>& columns) {
  filterSliceXYBody<true>(source, slice, yStride, nx, ny, boundary, rows, columns);
}
#endif
void filterSliceXY(const SourceRows& source, float* slice, int64_t yStride, int64_t nx, int64_t ny, Boundary boundary,
                   std::vector<float>& rows, std::vector<float>& columns) {
#ifdef ISOSPLINE_PREFILTER_AVX2_ROWS
  static const bool avx2 = cpuHasAvx2();
  if (avx2) return filterSliceXYAvx2(source, slice, yStride, nx, ny, boundary, rows, columns);
#endif
  filterSliceXYBaseline(source, slice, yStride, nx, ny, boundary, rows, columns);
}

}  // namespace

void prefilterLine(double* line, int64_t n, Boundary boundary) {
  if (n < 2) return;  // a single sample is its own coefficient under either extension
  filterLanes<1>(line, n, boundary);
}

void prefilterLine(float* line, int64_t n, Boundary boundary) {
  if (n < 2) return;
  filterLanes<1>(line, n, boundary);
}

void prefilterGrid(float* data, const Dims& dims, int64_t yStride, int64_t zStride,
                   Boundary boundary) {
  prefilterGridFrom(data, yStride, zStride, data, dims, yStride, zStride, boundary);
}

namespace {

// The x and y passes slice by slice, from the rows `sourceOf(k, buffer)` gives (buffer: kRowLanes
// rows of samples for a SliceSource), writing the coefficients (a copy along an axis with fewer
// than 2 samples), then the z pass over the whole grid.
template <class SourceOf>
void prefilterSlicesThenZ(const SourceOf& sourceOf, float* data, const Dims& dims, int64_t yStride, int64_t zStride,
                          Boundary boundary, const std::function<void(int64_t k)>& sourceSliceDone) {
  const int64_t nx = dims[0], ny = dims[1], nz = dims[2];
  if (nx <= 0 || ny <= 0 || nz <= 0) return;
  tbb::parallel_for(tbb::blocked_range<int64_t>(0, nz), [&](const tbb::blocked_range<int64_t>& range) {
    std::vector<float> rows(static_cast<std::size_t>(nx * kRowLanes));
    std::vector<float> columns(static_cast<std::size_t>(ny * kLanes));
    std::vector<float> buffer;
    for (int64_t k = range.begin(); k != range.end(); ++k) {
      filterSliceXY(sourceOf(k, buffer), data + k * zStride, yStride, nx, ny, boundary, rows, columns);
      if (sourceSliceDone) sourceSliceDone(k);
    }
  });
  if (nz >= 2) filterStridedAxis(data, nx, nz, zStride, ny, yStride, boundary);
}

}  // namespace

void prefilterGridFrom(const float* source, int64_t sourceYStride, int64_t sourceZStride, float* data,
                       const Dims& dims, int64_t yStride, int64_t zStride, Boundary boundary,
                       const std::function<void(int64_t k)>& sourceSliceDone) {
  prefilterSlicesThenZ(
      [&](int64_t k, std::vector<float>&) { return SourceRows{source + k * sourceZStride, sourceYStride}; }, data,
      dims, yStride, zStride, boundary, sourceSliceDone);
}

void prefilterGridFromSlices(const SliceSource& readSlice, float* data, const Dims& dims, int64_t yStride,
                             int64_t zStride, Boundary boundary) {
  const std::size_t bufferSamples = static_cast<std::size_t>(std::max<int64_t>(dims[0], 0)) * kRowLanes;
  prefilterSlicesThenZ(
      [&](int64_t k, std::vector<float>& buffer) {
        buffer.resize(bufferSamples);
        return SourceRows{nullptr, 0, &readSlice, k, buffer.data()};
      },
      data, dims, yStride, zStride, boundary, {});
}

}  // namespace isospline
