#include "isospline/field/cell_bounds.h"

#include "isospline/core/min_max.h"

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
// The AVX2 paths below (support rows, row windows, quantisation), each chosen at start-up by
// cpuHasAvx2 with a baseline beside it.
#define ISOSPLINE_BOUNDS_AVX2 1
#endif

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>
#include <tbb/parallel_sort.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <span>
#include <tuple>
#include <type_traits>

#include "isospline/core/check.h"
#include "isospline/core/cpu_features.h"
#include "isospline/core/error.h"
#include "isospline/core/timer.h"
#include "isospline/field/kernel.h"

namespace isospline {
namespace {

constexpr int kTopStep = 65535;
constexpr int64_t kM = CellBounds::kMacrocellCells;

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

// The taps a patch on cells [first, last) of one axis reads: one more on each side for the cubic
// splines (cell i uses taps i-1 .. i+2), the cells' own corners for trilinear (taps i .. i+1).
std::pair<int64_t, int64_t> supportTaps(int64_t first, int64_t last, bool cubic) {
  return cubic ? std::pair{first - 1, last + 1} : std::pair{first, last};
}

// --- The per-cell Bezier ranges of one macrocell (computeMacrocell) -------------------------------
//
// A cubic cell's 4 Bezier ordinates along an axis come from its 4 B-spline taps
// (bsplineSegmentToBezier); a macrocell of kM cells per axis reads kM + 3 taps and has 3 kM + 1
// distinct ordinates, as neighbouring cells share their end ordinate (the same expression on the
// same taps). Converting the whole support block separably, axis by axis, costs about a third of
// the conversions of cell-by-cell patches, and each pass runs over independent lanes.
constexpr int kTaps = kM + 3;
constexpr int kOrdinates = 3 * kM + 1;
constexpr int kRowLanes = 16;                         // kOrdinates padded: one x row of ordinates
constexpr int kSliceLanes = kOrdinates * kRowLanes;  // one z slice of x-y ordinates

// Along an outer axis: in[t * L + l] (t < kTaps) -> out[n * L + l] (n < kOrdinates), every lane
// alike. Cell a's ordinates are out[3a .. 3a + 3], from taps a .. a + 3: bsplineSegmentToBezier's
// expressions without its division by 6 (the divisions were most of the time); the caller
// divides the final min and max by 6^3 instead. The products by 4 and 2 are exact (powers of 2):
// an ordinate costs at most 2 rounded additions per axis.
template <int L, class T>
[[gnu::always_inline]] inline void convertOuterAxis(const T* in, T* out) {
  for (int a = 0; a <= kM; ++a) {
    const T* c0 = in + a * L;
    const T* c1 = c0 + L;
    const T* c2 = c1 + L;
    T* end = out + 3 * a * L;
    for (int l = 0; l < L; ++l) end[l] = c0[l] + 4 * c1[l] + c2[l];
    if (a == kM) break;
    T* b1 = end + L;
    T* b2 = b1 + L;
    for (int l = 0; l < L; ++l) {
      b1[l] = 4 * c1[l] + 2 * c2[l];
      b2[l] = 2 * c1[l] + 4 * c2[l];
    }
  }
}

// The same along a row held contiguously: taps c[0 .. kTaps) -> out[0 .. kOrdinates), times 6.
template <class T>
[[gnu::always_inline]] inline void convertRow(const T* c, T* out) {
  for (int a = 0; a <= kM; ++a) {
    out[3 * a] = c[a] + 4 * c[a + 1] + c[a + 2];
    if (a == kM) break;
    out[3 * a + 1] = 4 * c[a + 1] + 2 * c[a + 2];
    out[3 * a + 2] = 2 * c[a + 1] + 4 * c[a + 2];
  }
}

#ifdef ISOSPLINE_BOUNDS_AVX2
// convertRow on each of the 7 x 7 support rows of a macrocell whose 4 cells along x all exist
// (taps first[0] - 1 .. first[0] + 5 of each row), in float, 8 ordinates per instruction:
// ordinate n of the row is w0 t[a] + w1 t[a + 1] + w2 t[a + 2], a = n / 3, with (w0, w1, w2) =
// (1, 4, 1) at the cells' ends and (0, 4, 2), (0, 2, 4) inside, added in convertRow's order (a
// product by 0, 2 or 4 is exact): the same values. Lanes 13 .. 15 are 0. Returns the largest
// |tap| (NaN taps passed over, as the scalar loop does).
[[gnu::target("avx2"), gnu::always_inline]] inline __m256 rowOrdinates(__m256 t, __m256i i0, __m256i i1, __m256i i2,
                                                                      __m256 w0, __m256 w1, __m256 w2) {
  const __m256 a = _mm256_mul_ps(_mm256_permutevar8x32_ps(t, i0), w0);
  const __m256 b = _mm256_mul_ps(_mm256_permutevar8x32_ps(t, i1), w1);
  const __m256 c = _mm256_mul_ps(_mm256_permutevar8x32_ps(t, i2), w2);
  return _mm256_add_ps(_mm256_add_ps(a, b), c);
}
[[gnu::target("avx2")]] float convertSupportRowsAvx2(const SplineField& field, const std::array<int64_t, 3>& first,
                                                     const int64_t lastTap[3], float x[kTaps][kTaps][kRowLanes]) {
  // Lane 7 of a loaded row is 0 (masked out): the padding lanes read it.
  const __m256i tapsOnly = _mm256_setr_epi32(-1, -1, -1, -1, -1, -1, -1, 0);
  const __m256i first0 = _mm256_setr_epi32(0, 0, 0, 1, 1, 1, 2, 2), first1 = _mm256_setr_epi32(2, 3, 3, 3, 4, 7, 7, 7);
  const __m256 w0lo = _mm256_setr_ps(1, 0, 0, 1, 0, 0, 1, 0), w0hi = _mm256_setr_ps(0, 1, 0, 0, 1, 0, 0, 0);
  const __m256 w1lo = _mm256_setr_ps(4, 4, 2, 4, 4, 2, 4, 4), w1hi = _mm256_setr_ps(2, 4, 4, 2, 4, 0, 0, 0);
  const __m256 w2lo = _mm256_setr_ps(1, 2, 4, 1, 2, 4, 1, 2), w2hi = _mm256_setr_ps(4, 1, 2, 4, 1, 0, 0, 0);
  const __m256i one = _mm256_set1_epi32(1);
  const __m256i second0 = _mm256_add_epi32(first0, one), third0 = _mm256_add_epi32(second0, one);
  // The padding lanes' indices stay at 7 (t[7] = 0).
  const __m256i padding = _mm256_setr_epi32(0, 0, 0, 0, 0, -1, -1, -1);
  const __m256i seven = _mm256_set1_epi32(7);
  const __m256i second1 = _mm256_blendv_epi8(_mm256_add_epi32(first1, one), seven, padding);
  const __m256i third1 = _mm256_blendv_epi8(_mm256_add_epi32(second1, one), seven, padding);
  const __m256 magnitudeMask = _mm256_castsi256_ps(_mm256_set1_epi32(0x7fffffff));
  __m256 largest = _mm256_setzero_ps();
  for (int tz = 0; tz < kTaps; ++tz)
    for (int ty = 0; ty < kTaps; ++ty) {
      const float* row = field.coefficientRow(first[1] - 1 + std::min<int64_t>(ty, lastTap[1]),
                                              first[2] - 1 + std::min<int64_t>(tz, lastTap[2])) + first[0] - 1;
      const __m256 t = _mm256_maskload_ps(row, tapsOnly);
      largest = _mm256_max_ps(_mm256_and_ps(t, magnitudeMask), largest);  // a NaN lane keeps `largest`
      _mm256_store_ps(x[tz][ty], rowOrdinates(t, first0, second0, third0, w0lo, w1lo, w2lo));
      _mm256_store_ps(x[tz][ty] + 8, rowOrdinates(t, first1, second1, third1, w0hi, w1hi, w2hi));
    }
  alignas(32) float lanes[8];
  _mm256_store_ps(lanes, largest);
  return *std::max_element(lanes, lanes + 8);
}
#endif

// ranges[0] / ranges[1][c][b][a]: the min / max of 216 times the Bezier control points of cell
// (first + (a, b, c)), for a < count[0], b < count[1], c < count[2], computed in T (a partial
// macrocell at the volume's end reads its last support tap again in place of the missing ones,
// which only cells that do not exist would use). `maxAbs`: the largest |tap| read.
template <class T>
[[gnu::always_inline]] inline void macrocellScaledRanges(const SplineField& field, std::array<int64_t, 3> first,
                                                        std::array<int64_t, 3> count, T ranges[2][kM][kM][kM],
                                                        float& maxAbs) {
  // x first, per support row (the gathered rows are contiguous in x); then y per z slice with the
  // 13 x ordinates as lanes; then z with a slice's 13 x 16 as lanes.
  alignas(32) T x[kTaps][kTaps][kRowLanes];    // [z tap][y tap][x ordinate]
  alignas(32) T xy[kTaps][kSliceLanes];        // [z tap][y ordinate * 16 + x ordinate]
  alignas(32) T xyz[kOrdinates][kSliceLanes];  // [z ordinate][y ordinate * 16 + x ordinate]
  // Cell a reads taps a .. a + 3 (counted from first - 1): the last one used is count + 2.
  const int64_t lastTap[3] = {count[0] + 2, count[1] + 2, count[2] + 2};
  float largest = 0;
  bool rowsConverted = false;
#ifdef ISOSPLINE_BOUNDS_AVX2
  if constexpr (std::is_same_v<T, float>) {
    static const bool avx2 = cpuHasAvx2();
    if (avx2 && count[0] == kM) {
      largest = convertSupportRowsAvx2(field, first, lastTap, x);
      rowsConverted = true;
    }
  }
#endif
  for (int tz = 0; tz < kTaps && !rowsConverted; ++tz)  // the same, tap by tap
    for (int ty = 0; ty < kTaps; ++ty) {
      const float* row = field.coefficientRow(first[1] - 1 + std::min<int64_t>(ty, lastTap[1]),
                                              first[2] - 1 + std::min<int64_t>(tz, lastTap[2])) + first[0] - 1;
      T taps[kTaps];
      for (int tx = 0; tx < kTaps; ++tx) {
        const float tap = row[std::min<int64_t>(tx, lastTap[0])];
        const float magnitude = tap < 0 ? -tap : tap;
        largest = magnitude > largest ? magnitude : largest;
        taps[tx] = tap;
      }
      convertRow(taps, x[tz][ty]);
      for (int n = kOrdinates; n < kRowLanes; ++n) x[tz][ty][n] = 0;
    }
  maxAbs = largest;
  for (int tz = 0; tz < kTaps; ++tz) convertOuterAxis<kRowLanes>(&x[tz][0][0], xy[tz]);
  convertOuterAxis<kSliceLanes>(&xy[0][0], &xyz[0][0]);
  // Min and max separably too: over each cell's 4 z ordinates (lanes: the slice), its 4 y
  // ordinates (lanes: the row), then its 4 x ordinates.
  for (int c = 0; c < count[2]; ++c) {
    alignas(32) T lo[kSliceLanes], hi[kSliceLanes];
    for (int l = 0; l < kSliceLanes; ++l) lo[l] = hi[l] = xyz[3 * c][l];
    for (int r = 1; r < 4; ++r) {
      const T* v = xyz[3 * c + r];
      for (int l = 0; l < kSliceLanes; ++l) {
        lo[l] = v[l] < lo[l] ? v[l] : lo[l];
        hi[l] = v[l] > hi[l] ? v[l] : hi[l];
      }
    }
    for (int b = 0; b < count[1]; ++b) {
      T rowLo[kRowLanes], rowHi[kRowLanes];
      for (int l = 0; l < kRowLanes; ++l) rowLo[l] = lo[3 * b * kRowLanes + l], rowHi[l] = hi[3 * b * kRowLanes + l];
      for (int r = 1; r < 4; ++r) {
        const T* vLo = lo + (3 * b + r) * kRowLanes;
        const T* vHi = hi + (3 * b + r) * kRowLanes;
        for (int l = 0; l < kRowLanes; ++l) {
          rowLo[l] = vLo[l] < rowLo[l] ? vLo[l] : rowLo[l];
          rowHi[l] = vHi[l] > rowHi[l] ? vHi[l] : rowHi[l];
        }
      }
      for (int a = 0; a < count[0]; ++a) {
        const T* cLo = rowLo + 3 * a;
        const T* cHi = rowHi + 3 * a;
        ranges[0][c][b][a] = std::min(std::min(cLo[0], cLo[1]), std::min(cLo[2], cLo[3]));
        ranges[1][c][b][a] = std::max(std::max(cHi[0], cHi[1]), std::max(cHi[2], cHi[3]));
      }
    }
  }
}

// In double: the points differ from cellBezier's by the order of a few double roundings
// (~1e-16 relative), which the outward rounding to float and to the 16-bit grid absorbs.
// Compiled for AVX2 too and chosen at load time; "avx2" enables no FMA, so the bits are the same
// on every x86-64.
__attribute__((target_clones("avx2", "default"))) void macrocellBezierRangesDouble(
    const SplineField& field, std::array<int64_t, 3> first, std::array<int64_t, 3> count,
    double ranges[2][kM][kM][kM]) {
  float maxAbs;
  macrocellScaledRanges<double>(field, first, count, ranges, maxAbs);
  for (int c = 0; c < count[2]; ++c)
    for (int b = 0; b < count[1]; ++b)
      for (int a = 0; a < count[0]; ++a) ranges[0][c][b][a] /= 216, ranges[1][c][b][a] /= 216;
}

// In float, 8 lanes per AVX2 instruction instead of 4, widened by a rigorous bound of its
// roundings (docs/reconstruction.md, "Per-cell bounds"): every ordinate is a sum with positive
// weights (1, 4, 1 / 4, 2 / 2, 4 per axis, total 6^3) of the 343 float taps, formed by at most 6
// rounded additions along any path (products by 2 and 4 are exact), so it lies within
// gamma_6 * 216 * max|tap| of its exact value, gamma_6 = 6u / (1 - 6u), u = 2^-24; min and max
// are exact. Below 2^-126 (subnormal sums) an addition also errs by up to 2^-150 absolute.
// The slack below covers both, and the exact range lies inside [lo - slack, hi + slack] after the
// division by 216 (in double, rounded by ~1e-16 relative, absorbed as in the double path).
constexpr double kGamma6 = 6.0 * 0x1p-24 / (1.0 - 6.0 * 0x1p-24);
constexpr double kFloatBoundAbsolute = 0x1p-140;
// Taps beyond this could overflow float in the sums (216 |tap| <= FLT_MAX): the double path.
constexpr float kFloatPathMaxTap = 1e35f;

__attribute__((target_clones("avx2", "default"))) bool macrocellBezierRangesFloat(
    const SplineField& field, std::array<int64_t, 3> first, std::array<int64_t, 3> count,
    double ranges[2][kM][kM][kM]) {
  alignas(32) float scaled[2][kM][kM][kM];
  float maxAbs;
  macrocellScaledRanges<float>(field, first, count, scaled, maxAbs);
  if (!(maxAbs <= kFloatPathMaxTap)) return false;  // also NaN
  // (The factor just above 1 covers the rounding of the product itself.)
  const double slack = kGamma6 * double(maxAbs) * 1.0000001 + kFloatBoundAbsolute;
  for (int c = 0; c < count[2]; ++c)
    for (int b = 0; b < count[1]; ++b)
      for (int a = 0; a < count[0]; ++a) {
        ranges[0][c][b][a] = double(scaled[0][c][b][a]) / 216 - slack;
        ranges[1][c][b][a] = double(scaled[1][c][b][a]) / 216 + slack;
      }
  return true;
}

// The float path's slack may be at most this fraction of the macrocell's coefficient range, else
// the bounds would widen by more than a few 16-bit steps of a typical grid (values far from 0
// relative to their variation, as 1e6 + noise): the double path then.
constexpr double kFloatSlackShare = 1e-3;

// The per-cell Bezier ranges of one macrocell whose support's coefficients lie in `support`:
// the float path where its slack is small against that range, else the double one (also for
// taps too large for float sums).
void macrocellBezierRanges(const SplineField& field, std::array<int64_t, 3> first, std::array<int64_t, 3> count,
                           ValueRange support, double ranges[2][kM][kM][kM]) {
  const double largest = std::max(std::abs(double(support.lo)), std::abs(double(support.hi)));
  const bool floatFits = kGamma6 * largest <= kFloatSlackShare * (double(support.hi) - double(support.lo));
  if (!floatFits || !macrocellBezierRangesFloat(field, first, count, ranges))
    macrocellBezierRangesDouble(field, first, count, ranges);
}

// --- The macrocell ranges (the constructor's pass) --------------------------------------------

// Where the macrocells' x windows lie in a row of coefficients.
struct RowWindows {
  int64_t first, taps;    // the taps every window lies in: first .. first + taps - 1
  int64_t macrocells;     // windows per row
  int64_t fullWindows;    // windows 0 .. fullWindows - 1 are whole cubic windows (7 taps from 4 mx - 1)
  int64_t cells;          // cells along x
  bool cubic;
};

// The min and max of each macrocell's x window of one row, baseline: sliding minima and maxima
// over taps i, i + 1 (pair) and i .. i + 3 (quad), each one contiguous loop over independent
// lanes, after which a whole cubic window of 7 taps from s is min(quad[s], pair[s + 4],
// tap[s + 6]): 3 steps per macrocell instead of 7 (min and max are exact: the same result in any
// order). The whole windows only; rowWindowRanges adds the partial ones.
void rowWindowRangesBaseline(const float* row, const RowWindows& w, float* scratch, float* lo, float* hi) {
  const float* tap = row + w.first;
  float* pairLo = scratch;
  float* pairHi = pairLo + w.taps;
  float* quadLo = pairHi + w.taps;
  float* quadHi = quadLo + w.taps;
  for (int64_t i = 0; i + 1 < w.taps; ++i) {
    pairLo[i] = tap[i + 1] < tap[i] ? tap[i + 1] : tap[i];
    pairHi[i] = tap[i + 1] > tap[i] ? tap[i + 1] : tap[i];
  }
  for (int64_t i = 0; i + 3 < w.taps; ++i) {
    quadLo[i] = pairLo[i + 2] < pairLo[i] ? pairLo[i + 2] : pairLo[i];
    quadHi[i] = pairHi[i + 2] > pairHi[i] ? pairHi[i + 2] : pairHi[i];
  }
  // Macrocell mx's cubic window starts at tap 4 mx - 1, index 4 mx - 1 - first = kM mx.
  for (int64_t mx = 0; mx < w.fullWindows; ++mx) {
    const int64_t s = kM * mx;
    lo[mx] = std::min(std::min(quadLo[s], pairLo[s + 4]), tap[s + 6]);
    hi[mx] = std::max(std::max(quadHi[s], pairHi[s + 4]), tap[s + 6]);
  }
}

#ifdef ISOSPLINE_BOUNDS_AVX2
// The 4 tap positions of 8 consecutive blocks of 4 floats from b: c[p] lane l = tap p of block
// 0 2 4 6 1 3 5 7 (l = 0..7), by transposes within the 128-bit halves.
[[gnu::target("avx2"), gnu::always_inline]] inline void blockColumns(const float* b, __m256 c[4]) {
  const __m256 v0 = _mm256_loadu_ps(b), v1 = _mm256_loadu_ps(b + 8), v2 = _mm256_loadu_ps(b + 16),
               v3 = _mm256_loadu_ps(b + 24);
  const __m256 t0 = _mm256_unpacklo_ps(v0, v1), t1 = _mm256_unpackhi_ps(v0, v1);
  const __m256 t2 = _mm256_unpacklo_ps(v2, v3), t3 = _mm256_unpackhi_ps(v2, v3);
  c[0] = _mm256_shuffle_ps(t0, t2, _MM_SHUFFLE(1, 0, 1, 0));
  c[1] = _mm256_shuffle_ps(t0, t2, _MM_SHUFFLE(3, 2, 3, 2));
  c[2] = _mm256_shuffle_ps(t1, t3, _MM_SHUFFLE(1, 0, 1, 0));
  c[3] = _mm256_shuffle_ps(t1, t3, _MM_SHUFFLE(3, 2, 3, 2));
}

// The whole cubic windows 0 .. 8g - 1 of a row, eight at a time, for as many groups g as the row
// holds (the return value: 8g). Window mx is taps t[4 mx .. 4 mx + 6]: the block of 4 from 4 mx and
// the first 3 of the next block, so the blocks' columns and those of the blocks shifted by one
// give eight windows; a final permute puts them in order. About one instruction per tap instead
// of four.
[[gnu::target("avx2")]] int64_t cubicWindowsAvx2(const float* t, int64_t windows, int64_t taps, float* lo, float* hi) {
  const __m256i inOrder = _mm256_setr_epi32(0, 4, 1, 5, 2, 6, 3, 7);
  int64_t mx = 0;
  for (; mx + 8 <= windows && 4 * mx + 36 <= taps; mx += 8) {
    __m256 block[4], next[4];
    blockColumns(t + 4 * mx, block);
    blockColumns(t + 4 * mx + 4, next);
    const __m256 low = _mm256_min_ps(_mm256_min_ps(_mm256_min_ps(block[0], block[1]), _mm256_min_ps(block[2], block[3])),
                                     _mm256_min_ps(_mm256_min_ps(next[0], next[1]), next[2]));
    const __m256 high = _mm256_max_ps(_mm256_max_ps(_mm256_max_ps(block[0], block[1]), _mm256_max_ps(block[2], block[3])),
                                      _mm256_max_ps(_mm256_max_ps(next[0], next[1]), next[2]));
    _mm256_storeu_ps(lo + mx, _mm256_permutevar8x32_ps(low, inOrder));
    _mm256_storeu_ps(hi + mx, _mm256_permutevar8x32_ps(high, inOrder));
  }
  return mx;
}
#endif

// The min and max of each macrocell's x window of one row: the whole cubic windows eight at a time
// by AVX2 where the CPU has it, else by the baseline; the rest (under eight whole windows left
// over, a partial one, or trilinear's 5 taps) tap by tap.
void rowWindowRanges(const float* row, const RowWindows& w, float* scratch, float* lo, float* hi) {
  int64_t done = w.fullWindows;
#ifdef ISOSPLINE_BOUNDS_AVX2
  static const bool avx2 = cpuHasAvx2();
  if (avx2) done = cubicWindowsAvx2(row + w.first, w.fullWindows, w.taps, lo, hi);
  else
#endif
    rowWindowRangesBaseline(row, w, scratch, lo, hi);
  for (int64_t mx = done; mx < w.macrocells; ++mx) {
    const auto [x0, x1] = supportTaps(mx * kM, std::min(w.cells, (mx + 1) * kM), w.cubic);
    float l = row[x0], h = l;
    for (int64_t i = x0 + 1; i <= x1; ++i) {
      const float c = row[i];
      l = c < l ? c : l;
      h = c > h ? c : h;
    }
    lo[mx] = l;
    hi[mx] = h;
  }
}

// The macrocell pass reads each slice row by row, at about 5 GB/s per thread against the 14 GB/s
// a bare streaming read gets here: each row's loads wait for memory. Asking for the row
// kRowsAhead (16 rows, 32 KiB on the large CT) ahead into L2 took the pass from 0.16 to 0.14 s
// (2 threads, 5 alternations); into L1 4 rows ahead, as before, it gained nothing (the requests
// then compete with the loads for L1's few miss buffers).
constexpr int64_t kRowsAhead = 16;
// One request per cache line of the row's taps, as SplineField::prefetchTaps makes them for a box,
// but into L2. Written out here: routed through prefetchTaps (with the level as a parameter or
// a template argument) the bounds stage measured 0.02-0.03 s slower in three A/B sets of 5
// alternations, for a reason I did not find.
void requestRowIntoL2(const float* row, int64_t taps) {
  constexpr int64_t kLine = 64 / int64_t(sizeof(float));
  for (int64_t i = 0; i < taps; i += kLine) __builtin_prefetch(row + i, 0, 2);
  __builtin_prefetch(row + taps - 1, 0, 2);
}

// outLo = min(outLo, inLo), outHi = max(outHi, inHi), elementwise.
void minMaxInto(const float* inLo, const float* inHi, float* outLo, float* outHi, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) {
    outLo[i] = inLo[i] < outLo[i] ? inLo[i] : outLo[i];
    outHi[i] = inHi[i] > outHi[i] ? inHi[i] : outHi[i];
  }
}

}  // namespace

CellBounds::CellBounds(const SplineField& field) : field_(&field) {
  const Dims& n = field.dims();
  cellDims_ = cellGridDims(n);
  const uint64_t count = cellCount();
  if (count > std::numeric_limits<uint32_t>::max())
    throw Error(field.volume().source.empty() ? "volume" : field.volume().source,
                "more than 2^32 cells; cell ids are 32-bit");
  if (count == 0) return;

  // One pass over the coefficients: each macrocell's range over its support, separably. Per
  // support slice k: for each row (j, k), the min/max of each macrocell's x window (contiguous),
  // then over each macrocell's y window of rows; per layer of macrocells (one z range of kM + 3
  // slices) the min/max of those over the layer's slices. Consecutive layers share 3 slices, and
  // a task keeps them, so each slice is windowed about once.
  for (int a = 0; a < 3; ++a) macroDims_[a] = (cellDims_[a] + kM - 1) / kM;
  const uint64_t macros = uint64_t(macroDims_[0]) * macroDims_[1] * macroDims_[2];
  macroRanges_.resize(macros);
  // The macrocells' float ranges, quantised once the grid is known (below).
  std::vector<float> macroLo(macros), macroHi(macros);
  const bool cubic = field.reconstruction() != Reconstruction::Trilinear;
  const int64_t mxCount = macroDims_[0], myCount = macroDims_[1];
  // The taps of the row's first and last macrocells: every window lies in [rowFirst, rowLast].
  const int64_t rowFirst = supportTaps(0, std::min<int64_t>(cellDims_[0], kM), cubic).first;
  const int64_t rowLast = supportTaps((mxCount - 1) * kM, cellDims_[0], cubic).second;
  const int64_t rowTaps = rowLast - rowFirst + 1;
  const auto [y0, y1] = supportTaps(0, cellDims_[1], cubic);
  const int64_t rows = y1 - y0 + 1;
  // The x windows of macrocells 0 .. fullWindows - 1 are whole cubic windows of 7 taps.
  const int64_t fullWindows = cubic ? cellDims_[0] / kM : 0;
  const RowWindows rowWindows{rowFirst, rowTaps, mxCount, fullWindows, cellDims_[0], cubic};
  tbb::parallel_for(tbb::blocked_range<int64_t>(0, macroDims_[2]), [&](const tbb::blocked_range<int64_t>& r) {
    // Per support slice: each macrocell's range over its x and y windows in that slice
    // ([my][mx]: the row windows of the slice's rows, then the min/max over each macrocell's y
    // window of rows, while the slice's row windows are in cache). A layer of macrocells reads
    // kM + 3 slices and shares 3 with the next, so this task keeps the slices of its previous
    // layer and computes only the new ones; a layer is then the min/max over its slices.
    constexpr int kSlots = kM + 3;
    const auto perSlice = std::size_t(myCount * mxCount);
    std::vector<float> slotLo[kSlots], slotHi[kSlots];
    int64_t slotSlice[kSlots];
    for (int s = 0; s < kSlots; ++s) {
      slotLo[s].resize(perSlice);
      slotHi[s].resize(perSlice);
      slotSlice[s] = std::numeric_limits<int64_t>::min();
    }
    const auto taps = static_cast<std::size_t>(rowTaps);
    std::vector<float> scratch(4 * taps);
    std::vector<float> rowLo(std::size_t(rows * mxCount)), rowHi(rowLo.size());  // one slice's row windows
    std::vector<float> lo(perSlice), hi(perSlice);
    for (int64_t mz = r.begin(); mz != r.end(); ++mz) {
      const auto [z0, z1] = supportTaps(mz * kM, std::min(cellDims_[2], (mz + 1) * kM), cubic);
      int slotOf[kSlots];
      for (int64_t k = z0; k <= z1; ++k) {
        int slot = 0;
        while (slot < kSlots && slotSlice[slot] != k) ++slot;
        if (slot == kSlots) {  // not kept: compute it into a slot this layer does not use
          slot = 0;
          while (slotSlice[slot] >= z0 && slotSlice[slot] <= z1) ++slot;
          for (int64_t j = y0; j <= y1; ++j) {
            const std::size_t at = std::size_t((j - y0) * mxCount);
            if (j + kRowsAhead <= y1) requestRowIntoL2(field.coefficientRow(j + kRowsAhead, k) + rowWindows.first, rowTaps);
            rowWindowRanges(field.coefficientRow(j, k), rowWindows, scratch.data(), rowLo.data() + at, rowHi.data() + at);
          }
          // The y windows: x-contiguous loops over macrocells.
          for (int64_t my = 0; my < myCount; ++my) {
            const auto [wy0, wy1] = supportTaps(my * kM, std::min(cellDims_[1], (my + 1) * kM), cubic);
            float* outLo = slotLo[slot].data() + my * mxCount;
            float* outHi = slotHi[slot].data() + my * mxCount;
            const std::size_t first = std::size_t((wy0 - y0) * mxCount);
            std::copy_n(rowLo.begin() + std::ptrdiff_t(first), mxCount, outLo);
            std::copy_n(rowHi.begin() + std::ptrdiff_t(first), mxCount, outHi);
            for (int64_t j = wy0 + 1; j <= wy1; ++j) {
              const std::size_t at = std::size_t((j - y0) * mxCount);
              minMaxInto(rowLo.data() + at, rowHi.data() + at, outLo, outHi, std::size_t(mxCount));
            }
          }
          slotSlice[slot] = k;
        }
        slotOf[k - z0] = slot;
      }
      // The z window: the min/max over the layer's slices.
      const int slices = int(z1 - z0 + 1);
      std::copy(slotLo[slotOf[0]].begin(), slotLo[slotOf[0]].end(), lo.begin());
      std::copy(slotHi[slotOf[0]].begin(), slotHi[slotOf[0]].end(), hi.begin());
      for (int s = 1; s < slices; ++s) minMaxInto(slotLo[slotOf[s]].data(), slotHi[slotOf[s]].data(), lo.data(), hi.data(), perSlice);
      const uint64_t layer = uint64_t(mz) * uint64_t(myCount) * uint64_t(mxCount);
      std::copy(lo.begin(), lo.end(), macroLo.begin() + std::ptrdiff_t(layer));
      std::copy(hi.begin(), hi.end(), macroHi.begin() + std::ptrdiff_t(layer));
    }
  });

  // The quantisation grid spans the range of the coefficients in the cells' supports (the union
  // of the macrocell windows), which contains every Bezier control point: each one is a convex
  // combination of its cell's coefficients. Taken from the macrocell ranges, not from another
  // pass over the coefficients. One spare step at the top absorbs the rounding of
  // min + q * rangeStep_. A NaN-only window (lo > hi) is passed over here and keeps the whole
  // range in quantize().
  coefficientExtent_ = {parallelMinMax(macroLo).first, parallelMinMax(macroHi).second};
  const ValueRange& e = coefficientExtent_;
  rangeStep_ = e.hi > e.lo ? (double(e.hi) - double(e.lo)) / (kTopStep - 1) : 1.0;
  inverseStep_ = 1 / rangeStep_;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, macros, std::size_t{1} << 14), [&](const tbb::blocked_range<std::size_t>& r) {
    // In runs of one block of doubles, through quantizeRanges (3.7 M macrocells on the large CT).
    alignas(32) double lo[kMacrocellSize], hi[kMacrocellSize];
    for (std::size_t m = r.begin(); m < r.end(); m += kMacrocellSize) {
      const std::size_t count = std::min<std::size_t>(kMacrocellSize, r.end() - m);
      for (std::size_t q = 0; q < count; ++q) lo[q] = macroLo[m + q], hi[q] = macroHi[m + q];
      quantizeRanges(lo, hi, count, macroRanges_.data() + m);
    }
  });

  ranges_.reset(new QuantizedRange[macros * kMacrocellSize]);  // uninitialised on purpose
  computed_ = std::make_unique<std::atomic<uint8_t>[]>(macros);
}

CellBounds::~CellBounds() = default;

CellBounds::QuantizedRange CellBounds::quantize(double lo, double hi) const {
  if (!(lo <= hi)) return {0, kTopStep};  // non-finite data: never skip the cell
  // An estimate by the reciprocal of the step (off by one either way at worst), then exact
  // corrections against the grid values that toFloat rounds from: qlo the largest step whose
  // value is <= lo, qhi the smallest whose value is >= hi, clamped to the grid. (No floor, ceil
  // or division: this runs for every cell of every computed macrocell.)
  const double origin = coefficientExtent_.lo, top = kTopStep;
  auto grid = [&](int64_t q) { return origin + double(q) * rangeStep_; };
  const double xlo = (lo - origin) * inverseStep_, xhi = (hi - origin) * inverseStep_;
  int64_t qlo = xlo > 0 ? (xlo < top ? static_cast<int64_t>(xlo) : kTopStep) : 0;
  int64_t qhi = xhi > 0 ? (xhi < top ? static_cast<int64_t>(xhi) + 1 : kTopStep) : 0;
  while (qlo > 0 && grid(qlo) > lo) --qlo;
  while (qlo < kTopStep && grid(qlo + 1) <= lo) ++qlo;
  while (qhi < kTopStep && grid(qhi) < hi) ++qhi;
  while (qhi > 0 && grid(qhi - 1) >= hi) --qhi;
  return {static_cast<uint16_t>(qlo), static_cast<uint16_t>(qhi)};
}

namespace {

#ifdef ISOSPLINE_BOUNDS_AVX2
// CellBounds::quantize on 4 ranges per step. Its result is the unique pair that its loops stop
// at: qlo the largest step with grid(qlo) <= lo (or 0), qhi the smallest with grid(qhi) >= hi
// (or the top), grid(q) = origin + q * step rounded as there, which is non-decreasing in q. So any
// way to a pair that meets those conditions gives the same bits: here the same first estimate,
// one correction each way, and a check of the conditions; a lane that fails it (an estimate off
// by more than one step) is marked kRecompute for the caller to quantize one by one. Non-finite
// ranges (not lo <= hi) give the whole grid, as in quantize. out[q] = qlo | qhi << 16.
constexpr uint32_t kRecompute = kTopStep;  // qlo = 65535 > qhi = 0: never a result
[[gnu::target("avx2"), gnu::always_inline]] inline __m256d gridValue(__m256d origin, __m256d step, __m256d q) {
  return _mm256_add_pd(origin, _mm256_mul_pd(q, step));
}
// 1.0 where `condition` holds, else 0.
[[gnu::target("avx2"), gnu::always_inline]] inline __m256d oneWhere(__m256d condition) {
  return _mm256_and_pd(condition, _mm256_set1_pd(1.0));
}
[[gnu::target("avx2")]] void quantizeRangesAvx2(double originValue, double stepValue, double inverse, const double* lo,
                                                const double* hi, std::size_t n, uint32_t* out) {
  const __m256d o = _mm256_set1_pd(originValue), s = _mm256_set1_pd(stepValue), inv = _mm256_set1_pd(inverse);
  const __m256d zero = _mm256_setzero_pd(), one = _mm256_set1_pd(1.0), top = _mm256_set1_pd(kTopStep);
  std::size_t q = 0;
  for (; q + 4 <= n; q += 4) {
    const __m256d l = _mm256_loadu_pd(lo + q), h = _mm256_loadu_pd(hi + q);
    const __m256d xlo = _mm256_mul_pd(_mm256_sub_pd(l, o), inv), xhi = _mm256_mul_pd(_mm256_sub_pd(h, o), inv);
    // quantize's estimates: for 0 < x < top, trunc(x) = floor(x).
    __m256d qlo = _mm256_min_pd(_mm256_max_pd(_mm256_floor_pd(xlo), zero), top);
    __m256d qhi = _mm256_and_pd(_mm256_cmp_pd(xhi, zero, _CMP_GT_OQ),
                                _mm256_min_pd(_mm256_add_pd(_mm256_floor_pd(xhi), one), top));
    // One step each way, in the order of quantize's loops.
    qlo = _mm256_sub_pd(qlo, oneWhere(_mm256_and_pd(_mm256_cmp_pd(qlo, zero, _CMP_GT_OQ),
                                                    _mm256_cmp_pd(gridValue(o, s, qlo), l, _CMP_GT_OQ))));
    qlo = _mm256_add_pd(qlo, oneWhere(_mm256_and_pd(_mm256_cmp_pd(qlo, top, _CMP_LT_OQ),
                                                    _mm256_cmp_pd(gridValue(o, s, _mm256_add_pd(qlo, one)), l, _CMP_LE_OQ))));
    qhi = _mm256_add_pd(qhi, oneWhere(_mm256_and_pd(_mm256_cmp_pd(qhi, top, _CMP_LT_OQ),
                                                    _mm256_cmp_pd(gridValue(o, s, qhi), h, _CMP_LT_OQ))));
    qhi = _mm256_sub_pd(qhi, oneWhere(_mm256_and_pd(_mm256_cmp_pd(qhi, zero, _CMP_GT_OQ),
                                                    _mm256_cmp_pd(gridValue(o, s, _mm256_sub_pd(qhi, one)), h, _CMP_GE_OQ))));
    // Where the loops would stop.
    const __m256d loDone =
        _mm256_and_pd(_mm256_or_pd(_mm256_cmp_pd(qlo, zero, _CMP_EQ_OQ), _mm256_cmp_pd(gridValue(o, s, qlo), l, _CMP_LE_OQ)),
                      _mm256_or_pd(_mm256_cmp_pd(qlo, top, _CMP_EQ_OQ),
                                   _mm256_cmp_pd(gridValue(o, s, _mm256_add_pd(qlo, one)), l, _CMP_GT_OQ)));
    const __m256d hiDone =
        _mm256_and_pd(_mm256_or_pd(_mm256_cmp_pd(qhi, top, _CMP_EQ_OQ), _mm256_cmp_pd(gridValue(o, s, qhi), h, _CMP_GE_OQ)),
                      _mm256_or_pd(_mm256_cmp_pd(qhi, zero, _CMP_EQ_OQ),
                                   _mm256_cmp_pd(gridValue(o, s, _mm256_sub_pd(qhi, one)), h, _CMP_LT_OQ)));
    const __m128i packed = _mm_or_si128(_mm256_cvttpd_epi32(qlo), _mm_slli_epi32(_mm256_cvttpd_epi32(qhi), 16));
    const __m128i isDone = _mm_cmpeq_epi32(_mm256_cvttpd_epi32(oneWhere(_mm256_and_pd(loDone, hiDone))), _mm_set1_epi32(1));
    const __m128i isFinite = _mm_cmpeq_epi32(_mm256_cvttpd_epi32(oneWhere(_mm256_cmp_pd(l, h, _CMP_LE_OQ))), _mm_set1_epi32(1));
    __m128i result = _mm_blendv_epi8(_mm_set1_epi32(int(kRecompute)), packed, isDone);
    result = _mm_blendv_epi8(_mm_set1_epi32(int(uint32_t(kTopStep) << 16)), result, isFinite);
    _mm_storeu_si128(reinterpret_cast<__m128i*>(out + q), result);
  }
  for (; q < n; ++q) out[q] = kRecompute;
}
#endif

}  // namespace

void CellBounds::quantizeRanges(const double* lo, const double* hi, std::size_t n, QuantizedRange* out) const {
#ifdef ISOSPLINE_BOUNDS_AVX2
  static const bool avx2 = cpuHasAvx2();
  static_assert(sizeof(QuantizedRange) == sizeof(uint32_t));
  if (avx2) {
    alignas(32) uint32_t packed[kMacrocellSize];
    for (std::size_t first = 0; first < n; first += kMacrocellSize) {
      const std::size_t count = std::min<std::size_t>(kMacrocellSize, n - first);
      quantizeRangesAvx2(coefficientExtent_.lo, rangeStep_, inverseStep_, lo + first, hi + first, count, packed);
      for (std::size_t q = 0; q < count; ++q)
        out[first + q] = packed[q] == kRecompute ? quantize(lo[first + q], hi[first + q])
                                                 : QuantizedRange{uint16_t(packed[q] & 0xffff), uint16_t(packed[q] >> 16)};
    }
    return;
  }
#endif
  for (std::size_t q = 0; q < n; ++q) out[q] = quantize(lo[q], hi[q]);
}

ValueRange CellBounds::toFloat(QuantizedRange q) const {
  return {floatBelow(coefficientExtent_.lo + double(q.lo) * rangeStep_), floatAbove(coefficientExtent_.lo + double(q.hi) * rangeStep_)};
}

uint64_t CellBounds::macrocellOf(int64_t i, int64_t j, int64_t k) const {
  return uint64_t(i / kM) + uint64_t(macroDims_[0]) * (uint64_t(j / kM) + uint64_t(macroDims_[1]) * uint64_t(k / kM));
}

std::size_t CellBounds::slotOf(int64_t i, int64_t j, int64_t k) const {
  return std::size_t(macrocellOf(i, j, k)) * kMacrocellSize + std::size_t(i % kM + kM * (j % kM + kM * (k % kM)));
}

CellBounds::CellBox CellBounds::cellsOf(uint64_t m) const {
  const std::array<int64_t, 3> index{int64_t(m % macroDims_[0]), int64_t(m / macroDims_[0] % macroDims_[1]),
                                     int64_t(m / (uint64_t(macroDims_[0]) * macroDims_[1]))};
  CellBox box;
  for (int a = 0; a < 3; ++a) {
    box.lo[a] = index[a] * kM;
    box.hi[a] = std::min(cellDims_[a], box.lo[a] + kM);
  }
  return box;
}

void CellBounds::prefetchSupport(uint64_t m) const {
  const CellBox cells = cellsOf(m);
  const bool cubic = field_->reconstruction() != Reconstruction::Trilinear;
  std::array<int64_t, 3> lo, hi;
  for (int a = 0; a < 3; ++a) std::tie(lo[a], hi[a]) = supportTaps(cells.lo[a], cells.hi[a], cubic);
  field_->prefetchTaps(lo, hi);
}

void CellBounds::computeMacrocell(uint64_t m) const {
  const SplineField& field = *field_;
  const CellBox cells = cellsOf(m);
  const int64_t i0 = cells.lo[0], i1 = cells.hi[0], j0 = cells.lo[1], j1 = cells.hi[1], k0 = cells.lo[2],
                k1 = cells.hi[2];
  QuantizedRange* block = ranges_.get() + m * kMacrocellSize;
  auto store = [&](int64_t i, int64_t j, int64_t k, double lo, double hi) {
    block[(i - i0) + kM * ((j - j0) + kM * (k - k0))] = quantize(lo, hi);
  };
  if (field.reconstruction() == Reconstruction::Trilinear) {
    // Degree-elevated trilinear control points are convex combinations of the 8 corners and
    // include them: the range is exactly the corners' range, which is the trilinear
    // coefficientRange (taps i .. i+1).
    for (int64_t k = k0; k < k1; ++k)
      for (int64_t j = j0; j < j1; ++j)
        for (int64_t i = i0; i < i1; ++i) {
          const ValueRange corners = coefficientRange(i, j, k);
          store(i, j, k, corners.lo, corners.hi);
        }
    return;
  }
  // The Bezier control points of all the macrocell's cells at once, separably (the same points as
  // SplineField::cellBezier up to the order of the double roundings, which the outward rounding
  // to float absorbs: see the header), then each cell's min and max over its 4x4x4 of them.
  alignas(32) double ranges[2][kM][kM][kM];
  macrocellBezierRanges(field, {i0, j0, k0}, {i1 - i0, j1 - j0, k1 - k0}, toFloat(macroRanges_[m]), ranges);
  if (i1 - i0 == kM && j1 - j0 == kM && k1 - k0 == kM) {  // a whole one: ranges and block alike, a + kM (b + kM c)
    quantizeRanges(&ranges[0][0][0][0], &ranges[1][0][0][0], kMacrocellSize, block);
    return;
  }
  for (int64_t k = k0; k < k1; ++k)
    for (int64_t j = j0; j < j1; ++j)
      for (int64_t i = i0; i < i1; ++i)
        store(i, j, k, ranges[0][k - k0][j - j0][i - i0], ranges[1][k - k0][j - j0][i - i0]);
}

uint64_t CellBounds::ensureMacrocells(const std::vector<uint64_t>& macrocells) const {
  std::lock_guard lock(computeMutex_);
  std::vector<uint64_t> todo;
  for (uint64_t m : macrocells)
    if (!computed_[m].load(std::memory_order_acquire)) todo.push_back(m);
  // Isolated: while this thread waits for the pass, TBB must not hand it an outer task that could
  // call back into this object and block on the lock it holds.
  tbb::this_task_arena::isolate([&] {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, todo.size(), 16), [&](const tbb::blocked_range<std::size_t>& r) {
      for (std::size_t n = r.begin(); n != r.end(); ++n) {
        // The next macrocell's 7 x 7 support rows are scattered over the coefficients (2 KiB and
        // 1 MiB apart for a 512^2 slice): requested while this one is converted.
        if (n + 1 != r.end()) prefetchSupport(todo[n + 1]);
        computeMacrocell(todo[n]);
      }
    });
  });
  for (uint64_t m : todo) computed_[m].store(1, std::memory_order_release);
  computedCount_.fetch_add(todo.size(), std::memory_order_relaxed);
  return todo.size();
}

ValueRange CellBounds::bezierRange(int64_t i, int64_t j, int64_t k) const {
  const uint64_t m = macrocellOf(i, j, k);
  if (!computed_[m].load(std::memory_order_acquire)) ensureMacrocells({m});
  return toFloat(ranges_[slotOf(i, j, k)]);
}

ValueRange CellBounds::conservativeRange(int64_t i, int64_t j, int64_t k) const {
  const uint64_t m = macrocellOf(i, j, k);
  if (computed_[m].load(std::memory_order_acquire)) return toFloat(ranges_[slotOf(i, j, k)]);
  return toFloat(macroRanges_[m]);
}

ValueRange CellBounds::coefficientRange(int64_t i, int64_t j, int64_t k) const {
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

std::vector<uint32_t> CellBounds::activeCells(double iso, CellSelectionStats* stats) const {
  const Stopwatch watch;
  std::vector<uint32_t> starts;
  std::vector<uint32_t> result = activeCellsByMacrocell(iso, starts, stats);
  // One ascending list (the primitives' order, and with it the image, does not depend on the
  // thread count).
  tbb::parallel_sort(result.begin(), result.end());
  if (stats) stats->seconds = watch.seconds();
  return result;
}

std::vector<uint32_t> CellBounds::activeCellsByMacrocell(double iso, std::vector<uint32_t>& macrocellStarts,
                                                         CellSelectionStats* stats) const {
  const Stopwatch watch;
  std::vector<uint32_t> result;
  macrocellStarts.assign(1, 0);
  CellSelectionStats local;
  auto finish = [&] {
    local.seconds = watch.seconds();
    if (stats) *stats = local;
  };
  if (macroRanges_.empty() || !std::isfinite(iso)) {
    finish();
    return result;
  }
  // The stored steps whose float bounds (as bezierRange returns them) admit iso: lo steps
  // 0..maxLo and hi steps minHi..top. Both float bounds are monotone in the step.
  auto loBound = [&](int64_t q) { return double(floatBelow(coefficientExtent_.lo + double(q) * rangeStep_)); };
  auto hiBound = [&](int64_t q) { return double(floatAbove(coefficientExtent_.lo + double(q) * rangeStep_)); };
  if (loBound(0) > iso || hiBound(kTopStep) < iso) {
    finish();
    return result;
  }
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
  auto admits = [&](QuantizedRange q) { return q.lo <= maxLo && q.hi >= minHi; };

  // A macrocell's quantised range contains each of its cells' (quantisation rounds monotonely and
  // outwards), so the macrocells that do not admit iso hold no active cell: exactly the cells the
  // full per-cell pass would select.
  std::vector<uint64_t> candidates;
  for (uint64_t m = 0; m < macroRanges_.size(); ++m)
    if (admits(macroRanges_[m])) candidates.push_back(m);
  local.candidateMacrocells = candidates.size();
  local.computedMacrocells = ensureMacrocells(candidates);
  local.reusedMacrocells = local.candidateMacrocells - local.computedMacrocells;

  // Per candidate macrocell its active ids (ascending within it), concatenated in macrocell order.
  // Two passes, no per-macrocell allocation: count each candidate's active cells, then write
  // them at their prefix offsets.
  auto forEachActive = [&](uint64_t m, auto&& visit) {
    const CellBox c = cellsOf(m);
    const QuantizedRange* block = ranges_.get() + m * kMacrocellSize;
    for (int64_t k = c.lo[2]; k < c.hi[2]; ++k)
      for (int64_t j = c.lo[1]; j < c.hi[1]; ++j)
        for (int64_t i = c.lo[0]; i < c.hi[0]; ++i)
          if (admits(block[(i - c.lo[0]) + kM * ((j - c.lo[1]) + kM * (k - c.lo[2]))])) visit(i, j, k);
  };
  std::vector<uint32_t> offsets(candidates.size() + 1, 0);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, candidates.size(), 64), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t n = r.begin(); n != r.end(); ++n) {
      uint32_t count = 0;
      forEachActive(candidates[n], [&](int64_t, int64_t, int64_t) { ++count; });
      offsets[n + 1] = count;
    }
  });
  std::size_t nonEmpty = 0;
  for (std::size_t n = 0; n < candidates.size(); ++n) nonEmpty += offsets[n + 1] > 0, offsets[n + 1] += offsets[n];
  result.resize(offsets.back());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, candidates.size(), 64), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t n = r.begin(); n != r.end(); ++n) {
      uint32_t* out = result.data() + offsets[n];
      forEachActive(candidates[n], [&](int64_t i, int64_t j, int64_t k) { *out++ = cellId(i, j, k); });
    }
  });
  macrocellStarts.reserve(nonEmpty + 1);
  for (std::size_t n = 0; n < candidates.size(); ++n)
    if (offsets[n + 1] > offsets[n]) macrocellStarts.push_back(offsets[n + 1]);
  finish();
  return result;
}

std::size_t CellBounds::memoryBytes() const {
  return std::size_t(computedMacrocells()) * kMacrocellSize * sizeof(QuantizedRange) +
         macroRanges_.size() * sizeof(QuantizedRange);
}

}  // namespace isospline
