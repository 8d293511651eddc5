// The float first pass of the per-cell root finder (docs/root_finding.md, "Float first pass").
//
// The same contraction as the double pass, in float and in another order: z first (rows of 16
// contiguous control points), then y, the merge of the y and z indices (k + l), then x. The
// kernel exists four times: plain loops (the reference, any CPU), SSE2 intrinsics (the x86-64
// baseline), AVX2 intrinsics in a target("avx2") function and AVX-512 ones in a target("avx512f,
// ...") one, the vector ones doing the scalar one's operations lane by lane; the CPU picks one at
// start-up. Binomial weights C(3, j) are folded
// into the float matrices and the final 1 / C(9, m) is never applied (it does not change a sign),
// so each path from a control point to a coefficient sees at most kFloatRoundings roundings
// whatever order the sums take.
//
// This header holds the float pass for the files that compile it: float_reject.cpp (the public
// functions of float_reject.h, for the x86-64 baseline), the root finder's (root_find_kernels.h)
// and the cells' callbacks for AVX2 and AVX-512 CPUs (iso_geometry_avx2.cpp,
// iso_geometry_avx512.cpp; core/cpu_features.h, KernelTarget). All of it has internal linkage, so each file has its own copy, compiled for its
// own target and inlined into its own callers; floatPassProof is proveFloatPass here.
#pragma once


#include "isospline/core/cpu_features.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

#if (defined(__x86_64__) || defined(__i386__)) && (defined(__GNUC__) || defined(__clang__))
#define ISOSPLINE_HAVE_AVX2_CLONE 1
#endif
#if defined(__SSE2__)
#define ISOSPLINE_HAVE_SSE2 1
#endif

#include "isospline/trace/float_reject.h"

// A file that includes this header runs only some of these helpers.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"

namespace isospline::float_reject_kernel {
namespace {


constexpr double binom3[4] = {1, 3, 3, 1};

// gamma_n = n u / (1 - n u) (Higham, Lemma 3.1): |prod (1 + delta_i)^(+-1) - 1| <= gamma_n for
// n roundings of unit roundoff u.
constexpr double gamma(int n, double u) { return n * u / (1 - n * u); }
constexpr double kUnitFloat = 0x1p-24, kUnitDouble = 0x1p-53;
// Roundings on one path control point -> coefficient. Float pass: P - iso (1), z stage
// (product + 3 sums: 4), y stage (4), merge of k + l (<= 4 terms: 3), x stage (4), anti-diagonal
// sum n + j = m (<= 4 terms: 3) = 19, plus the float rounding of the three weight matrices (3).
constexpr int kFloatRoundings = 19 + 3;
// Double pass (root_find.cpp, segmentCoefficients): P - iso (1), x (4), y (4), the binomial
// product and merge (1 + 3), z (1 + 3), binom3[l] (1), the sum over n + l = m (3), the rounded
// 1 / C(9, m) and its product (2) = 23, plus the double products C(3, j) M of the float weights
// (3).
constexpr int kDoubleRoundings = 23 + 3;
// Relative bound per unit of sum |weight| |P - iso|, with 2^-20 of itself as margin for the
// cross terms and the double rounding in computing the bound itself.
constexpr double kRelativeBound =
    (gamma(kFloatRoundings, kUnitFloat) + gamma(kDoubleRoundings, kUnitDouble)) * (1 + 0x1p-20);
// Underflow: every float or double operation (fewer than 2^11 in all) may lose up to 2^-126
// absolutely (flush to zero under FTZ/DAZ), and later stages amplify that by less than 2^10
// when every blossom column sum is <= 2; a flushed weight costs less than 2^-110 |P - iso|.
// Both are covered by 2^-100 (1 + max |P - iso|).
constexpr double kAbsoluteSlack = 0x1p-100;
// Input the bound is derived for: blossom column sums (sum_a |M[a][j]|, 1 inside the cell,
// 1 + a few ulp on a clipped segment) up to this; |P - iso| and |iso| far below float overflow.
constexpr double kMaxColumnSum = 2;
constexpr double kMaxMagnitude = 0x1p100;

// What a kernel computes from the control points and the blossoms: C(9, m) times the degree-9
// coefficients and max |P - isoF| in float, and per axis the largest blossom column sum
// max_j sum_a |M[a][j]| in double (NaN when one exceeds kMaxColumnSum or is NaN).
struct KernelOutput {
  float scaled[10];
  float maxAbs;
  double columnSum[3];
};

// The scalar code (kernelScalar) is the reference for the order of every sum (written out below);
// the SSE2 and AVX2 code perform the same operations on the same values in the same order, lane
// by lane, so all give the same floats (tested), and the rounding count of the bound holds.

// Larger of the two; a NaN x is dropped (a NaN control point makes every coefficient NaN, and
// NaN coefficients fail the sign test anyway).
inline float larger(float m, float x) { return x > m ? x : m; }

// (((w0 x0 + w1 x1) + w2 x2) + w3 x3): every contraction stage's sum.
inline float dot4(float w0, float x0, float w1, float x1, float w2, float x2, float w3, float x3) {
  return ((w0 * x0 + w1 * x1) + w2 * x2) + w3 * x3;
}

// The merge of two indices into n = k + l: the terms rows[l][k] with k + l = n, in increasing
// l, summed left to right.
template <class Row, class Add>
Row mergedRow(const Row (&rows)[4][4], int n, Add add) {
  const int lFirst = n > 3 ? n - 3 : 0, lLast = n < 3 ? n : 3;
  Row sum = rows[lFirst][n - lFirst];
  for (int l = lFirst + 1; l <= lLast; ++l) sum = add(sum, rows[l][n - l]);
  return sum;
}

// The anti-diagonal sums out[m] = sum_{n + j = m} w[n][j] (n in 0..6, j in 0..3), in increasing
// n; shared by both kernels.
inline void antiDiagonals(const float w[][4], float out[10]) {
#pragma GCC unroll 10
  for (int m = 0; m < 10; ++m) {
    const int nFirst = m > 3 ? m - 3 : 0, nLast = m < 6 ? m : 6;
    float sum = w[nFirst][m - nFirst];
#pragma GCC unroll 4
    for (int n = nFirst + 1; n <= nLast; ++n) sum += w[n][m - n];
    out[m] = sum;
  }
}

void kernelScalar(const float* bezier, const SegmentBlossoms& blossoms, float isoF,
                  KernelOutput& out) {
  // Weights C(3, j) M[a][j] (product in double, rounded once to float) and column sums.
  float weights[3][4][4];
  for (int axis = 0; axis < 3; ++axis) {
    const auto& m = blossoms.m[axis];
    double columnMax = 0;
    for (int j = 0; j < 4; ++j) {
      const double sum =
          ((std::fabs(m[0][j]) + std::fabs(m[1][j])) + std::fabs(m[2][j])) + std::fabs(m[3][j]);
      if (!(sum <= kMaxColumnSum)) columnMax = NAN;  // stays NaN
      if (sum > columnMax) columnMax = sum;
      for (int a = 0; a < 4; ++a) weights[axis][a][j] = static_cast<float>(binom3[j] * m[a][j]);
    }
    out.columnSum[axis] = columnMax;
  }
  const auto& wx = weights[0];
  const auto& wy = weights[1];
  const auto& wz = weights[2];
  float p[64];  // P - iso, layout a + 4 (b + 4 c)
  for (int i = 0; i < 64; ++i) p[i] = bezier[i] - isoF;
  out.maxAbs = 0;
  for (float v : p) out.maxAbs = larger(out.maxAbs, std::fabs(v));
  // z: t[l][b][a] = sum_c wz[c][l] p[c][b][a].
  float t[4][16];
  for (int l = 0; l < 4; ++l)
    for (int ba = 0; ba < 16; ++ba)
      t[l][ba] =
          dot4(wz[0][l], p[ba], wz[1][l], p[16 + ba], wz[2][l], p[32 + ba], wz[3][l], p[48 + ba]);
  // y: u[l][k][a] = sum_b wy[b][k] t[l][b][a].
  std::array<float, 4> u[4][4];
  for (int l = 0; l < 4; ++l)
    for (int k = 0; k < 4; ++k)
      for (int a = 0; a < 4; ++a)
        u[l][k][a] = dot4(wy[0][k], t[l][a], wy[1][k], t[l][4 + a], wy[2][k], t[l][8 + a], wy[3][k],
                          t[l][12 + a]);
  // x after merging n = k + l: w[n][j] = sum_a v[n][a] wx[a][j].
  float w[7][4];
  for (int n = 0; n < 7; ++n) {
    const auto v = mergedRow(u, n, [](std::array<float, 4> x, const std::array<float, 4>& y) {
      for (int a = 0; a < 4; ++a) x[a] += y[a];
      return x;
    });
    for (int j = 0; j < 4; ++j)
      w[n][j] = dot4(v[0], wx[0][j], v[1], wx[1][j], v[2], wx[2][j], v[3], wx[3][j]);
  }
  antiDiagonals(w, out.scaled);
}

#ifdef ISOSPLINE_HAVE_SSE2
// dot4 on 4 lanes.
inline __m128 dot4v(__m128 w0, __m128 x0, __m128 w1, __m128 x1, __m128 w2, __m128 x2, __m128 w3,
                    __m128 x3) {
  const __m128 s01 = _mm_add_ps(_mm_mul_ps(w0, x0), _mm_mul_ps(w1, x1));
  return _mm_add_ps(_mm_add_ps(s01, _mm_mul_ps(w2, x2)), _mm_mul_ps(w3, x3));
}

// Four float lanes (SSE2, part of every x86-64): vector 4 c + b holds row (b, c) of the control
// points, the 4 lanes a. The same operations as kernelScalar, lane by lane.
void kernelSse2(const float* bezier, const SegmentBlossoms& blossoms, float isoF,
                KernelOutput& out) {
  alignas(16) float weights[3][4][4];
  const __m128d binomialsLo = _mm_setr_pd(1, 3), binomialsHi = _mm_setr_pd(3, 1);
  const __m128d absMaskD = _mm_castsi128_pd(_mm_set1_epi64x(0x7fffffffffffffff));
  for (int axis = 0; axis < 3; ++axis) {
    __m128d lo[4], hi[4];  // M[a][0..1], M[a][2..3]
    for (int a = 0; a < 4; ++a) {
      lo[a] = _mm_loadu_pd(blossoms.m[axis][a]);
      hi[a] = _mm_loadu_pd(blossoms.m[axis][a] + 2);
      _mm_store_ps(weights[axis][a], _mm_movelh_ps(_mm_cvtpd_ps(_mm_mul_pd(binomialsLo, lo[a])),
                                                   _mm_cvtpd_ps(_mm_mul_pd(binomialsHi, hi[a]))));
    }
    auto columnSums = [&](const __m128d(&x)[4]) {
      return _mm_add_pd(
          _mm_add_pd(_mm_add_pd(_mm_and_pd(x[0], absMaskD), _mm_and_pd(x[1], absMaskD)),
                     _mm_and_pd(x[2], absMaskD)),
          _mm_and_pd(x[3], absMaskD));
    };
    const __m128d sumsLo = columnSums(lo), sumsHi = columnSums(hi);
    const __m128d limit = _mm_set1_pd(kMaxColumnSum);
    const bool ok = (_mm_movemask_pd(_mm_cmple_pd(sumsLo, limit)) &
                     _mm_movemask_pd(_mm_cmple_pd(sumsHi, limit))) == 0x3;
    alignas(16) double s[4];
    _mm_store_pd(s, sumsLo);
    _mm_store_pd(s + 2, sumsHi);
    out.columnSum[axis] = ok ? std::max(std::max(s[0], s[1]), std::max(s[2], s[3])) : NAN;
  }
  const auto& wx = weights[0];
  const auto& wy = weights[1];
  const auto& wz = weights[2];

  const __m128 iso4 = _mm_set1_ps(isoF);
  const __m128 absMask = _mm_castsi128_ps(_mm_set1_epi32(0x7fffffff));
  __m128 p[16];
  __m128 maxLanes = _mm_setzero_ps();
  for (int i = 0; i < 16; ++i) {
    p[i] = _mm_sub_ps(_mm_loadu_ps(bezier + 4 * i), iso4);
    maxLanes = _mm_max_ps(_mm_and_ps(p[i], absMask), maxLanes);  // NaN dropped, as above
  }
  maxLanes = _mm_max_ps(maxLanes, _mm_movehl_ps(maxLanes, maxLanes));
  out.maxAbs = _mm_cvtss_f32(_mm_max_ss(maxLanes, _mm_shuffle_ps(maxLanes, maxLanes, 1)));

  // z: t[l][b], lanes a.
  __m128 t[4][4];
  for (int l = 0; l < 4; ++l)
    for (int b = 0; b < 4; ++b)
      t[l][b] = dot4v(_mm_set1_ps(wz[0][l]), p[b], _mm_set1_ps(wz[1][l]), p[4 + b],
                      _mm_set1_ps(wz[2][l]), p[8 + b], _mm_set1_ps(wz[3][l]), p[12 + b]);
  // y: u[l][k], lanes a.
  __m128 u[4][4];
  for (int l = 0; l < 4; ++l)
    for (int k = 0; k < 4; ++k)
      u[l][k] = dot4v(_mm_set1_ps(wy[0][k]), t[l][0], _mm_set1_ps(wy[1][k]), t[l][1],
                      _mm_set1_ps(wy[2][k]), t[l][2], _mm_set1_ps(wy[3][k]), t[l][3]);
  // Merge n = k + l, then x: w[n], lanes j.
  __m128 wxRow[4];
  for (int a = 0; a < 4; ++a) wxRow[a] = _mm_load_ps(wx[a]);
  alignas(16) float w[7][4];
  for (int n = 0; n < 7; ++n) {
    const __m128 v = mergedRow(u, n, [](__m128 x, __m128 y) { return _mm_add_ps(x, y); });
    _mm_store_ps(w[n],
                 dot4v(_mm_shuffle_ps(v, v, 0x00), wxRow[0], _mm_shuffle_ps(v, v, 0x55), wxRow[1],
                       _mm_shuffle_ps(v, v, 0xaa), wxRow[2], _mm_shuffle_ps(v, v, 0xff), wxRow[3]));
  }
  antiDiagonals(w, out.scaled);
}
#endif

#ifdef ISOSPLINE_HAVE_AVX2_CLONE
// dot4 on 8 lanes. (A function, not a lambda: a lambda in a target("avx2") function does not
// inherit the target.)
[[gnu::target("avx2")]] inline __m256 dot4v(__m256 w0, __m256 x0, __m256 w1, __m256 x1, __m256 w2,
                                            __m256 x2, __m256 w3, __m256 x3) {
  const __m256 s01 = _mm256_add_ps(_mm256_mul_ps(w0, x0), _mm256_mul_ps(w1, x1));
  return _mm256_add_ps(_mm256_add_ps(s01, _mm256_mul_ps(w2, x2)), _mm256_mul_ps(w3, x3));
}

// Lane L of row n's placement: element L - n of row n (in pairs[n / 2] at lane 4 (n % 2) + L - n)
// where 0 <= L - n <= 3, else -0.
struct AntiDiagonalPlacement {
  alignas(32) int index[7][8];
  alignas(32) int inside[7][8];
};
constexpr AntiDiagonalPlacement antiDiagonalPlacement() {
  AntiDiagonalPlacement p{};
  for (int n = 0; n < 7; ++n)
    for (int lane = 0; lane < 8; ++lane) {
      const int j = lane - n;
      p.index[n][lane] = j >= 0 && j <= 3 ? 4 * (n % 2) + j : 0;
      p.inside[n][lane] = j >= 0 && j <= 3 ? -1 : 0;
    }
  return p;
}
constexpr AntiDiagonalPlacement kAntiDiagonals = antiDiagonalPlacement();

// antiDiagonals on the rows as the x stage leaves them in registers: out[0..7] as one vector that
// starts at -0 and adds row n placed at lanes n..n+3 (-0 elsewhere), n increasing. -0 is exact
// for addition (-0 + x = x + -0 = x for every x, signed zeros and NaN included), so every lane
// performs antiDiagonals' sum in its order: the same floats (tested). out[0..7] leaves in one
// 32-byte store and out[8..9] in one 8-byte store, which the sign test's loads of the same widths
// read back without waiting (a wide load over narrower stores stalls until they retire).
[[gnu::target("avx2")]] inline void antiDiagonalsAvx2(const __m256 (&pairs)[4], float out[10]) {
  const __m256 negativeZero = _mm256_set1_ps(-0.0f);
  __m256 sums = negativeZero;
  for (int n = 0; n < 7; ++n) {
    const __m256i index = _mm256_load_si256(reinterpret_cast<const __m256i*>(kAntiDiagonals.index[n]));
    const __m256 inside = _mm256_castsi256_ps(_mm256_load_si256(reinterpret_cast<const __m256i*>(kAntiDiagonals.inside[n])));
    sums = _mm256_add_ps(sums, _mm256_blendv_ps(negativeZero, _mm256_permutevar8x32_ps(pairs[n / 2], index), inside));
  }
  _mm256_storeu_ps(out, sums);
  // out[8] = w[5][3] + w[6][2] and out[9] = w[6][3], as antiDiagonals sums them.
  const __m128 row5 = _mm256_extractf128_ps(pairs[2], 1), row6 = _mm256_castps256_ps128(pairs[3]);
  const __m128 first = _mm_movehl_ps(row6, _mm_shuffle_ps(row5, row5, 0xff));  // (w53, w53, w62, w63)
  // lane 0: w53 + w62; lane 1: -0 + w63.
  const __m128 tail = _mm_add_ps(_mm_unpacklo_ps(_mm_shuffle_ps(first, first, 0x00), _mm_set1_ps(-0.0f)),
                                 _mm_shuffle_ps(first, first, 0x0e));
  _mm_storel_pi(reinterpret_cast<__m64*>(out + 8), tail);
}

// The kernels' float weights C(3, j) M[a][j] (product in double, rounded once) and the column
// sums of |M| per axis, a row M[a][0..3] per 4 double lanes: kernelScalar's operations.
[[gnu::target("avx2"), gnu::always_inline]] inline void weightsAvx2(const SegmentBlossoms& blossoms,
                                                                     float (&weights)[3][4][4], KernelOutput& out) {
  const __m256d binomials = _mm256_setr_pd(1, 3, 3, 1);
  const __m256d absMaskD = _mm256_castsi256_pd(_mm256_set1_epi64x(0x7fffffffffffffff));
  for (int axis = 0; axis < 3; ++axis) {
    __m256d rows[4];
    for (int a = 0; a < 4; ++a) {
      rows[a] = _mm256_loadu_pd(blossoms.m[axis][a]);
      _mm_store_ps(weights[axis][a], _mm256_cvtpd_ps(_mm256_mul_pd(binomials, rows[a])));
    }
    const __m256d sums = _mm256_add_pd(
        _mm256_add_pd(
            _mm256_add_pd(_mm256_and_pd(rows[0], absMaskD), _mm256_and_pd(rows[1], absMaskD)),
            _mm256_and_pd(rows[2], absMaskD)),
        _mm256_and_pd(rows[3], absMaskD));
    const __m256d ok = _mm256_cmp_pd(sums, _mm256_set1_pd(kMaxColumnSum), _CMP_LE_OQ);
    alignas(32) double s[4];
    _mm256_store_pd(s, sums);
    out.columnSum[axis] =
        _mm256_movemask_pd(ok) == 0xf ? std::max(std::max(s[0], s[1]), std::max(s[2], s[3])) : NAN;
  }
}

// Eight float lanes: the 64 control points are 8 vectors, vector 2 c + h holding b = 2 h, 2 h + 1
// (4 a each) of layer c. Every arithmetic intrinsic below is one of the scalar code's operations
// on independent lanes; the shuffles only move values.
[[gnu::target("avx2")]] void kernelAvx2(const float* bezier, const SegmentBlossoms& blossoms,
                                        float isoF, KernelOutput& out) {
  alignas(16) float weights[3][4][4];
  weightsAvx2(blossoms, weights, out);
  const auto& wx = weights[0];
  const auto& wy = weights[1];
  const auto& wz = weights[2];

  const __m256 iso8 = _mm256_set1_ps(isoF);
  const __m256 absMask = _mm256_castsi256_ps(_mm256_set1_epi32(0x7fffffff));
  __m256 p[8];
  __m256 maxLanes = _mm256_setzero_ps();
  for (int i = 0; i < 8; ++i) {
    p[i] = _mm256_sub_ps(_mm256_loadu_ps(bezier + 8 * i), iso8);
    maxLanes = _mm256_max_ps(_mm256_and_ps(p[i], absMask), maxLanes);  // NaN dropped, as above
  }
  __m128 max4 = _mm_max_ps(_mm256_castps256_ps128(maxLanes), _mm256_extractf128_ps(maxLanes, 1));
  max4 = _mm_max_ps(max4, _mm_movehl_ps(max4, max4));
  out.maxAbs = _mm_cvtss_f32(_mm_max_ss(max4, _mm_shuffle_ps(max4, max4, 1)));

  // z: t[l] as two vectors (b = 0, 1 and b = 2, 3).
  __m256 t[4][2];
  for (int l = 0; l < 4; ++l)
    for (int h = 0; h < 2; ++h)
      t[l][h] = dot4v(_mm256_set1_ps(wz[0][l]), p[h], _mm256_set1_ps(wz[1][l]), p[2 + h],
                      _mm256_set1_ps(wz[2][l]), p[4 + h], _mm256_set1_ps(wz[3][l]), p[6 + h]);
  // y: lanes (k = 2 q, a) and (k = 2 q + 1, a); row b of t[l] repeated in both halves.
  __m256 wyPair[4][2];
  for (int b = 0; b < 4; ++b)
    for (int q = 0; q < 2; ++q)
      wyPair[b][q] = _mm256_setr_m128(_mm_set1_ps(wy[b][2 * q]), _mm_set1_ps(wy[b][2 * q + 1]));
  __m128 u[4][4];  // u[l][k], 4 lanes a
  for (int l = 0; l < 4; ++l) {
    const __m256 row[4] = {_mm256_permute2f128_ps(t[l][0], t[l][0], 0x00),
                           _mm256_permute2f128_ps(t[l][0], t[l][0], 0x11),
                           _mm256_permute2f128_ps(t[l][1], t[l][1], 0x00),
                           _mm256_permute2f128_ps(t[l][1], t[l][1], 0x11)};
    for (int q = 0; q < 2; ++q) {
      const __m256 pair = dot4v(wyPair[0][q], row[0], wyPair[1][q], row[1], wyPair[2][q], row[2],
                                wyPair[3][q], row[3]);
      u[l][2 * q] = _mm256_castps256_ps128(pair);
      u[l][2 * q + 1] = _mm256_extractf128_ps(pair, 1);
    }
  }
  // Merge n = k + l, then x on pairs of rows (n = 2 q, 2 q + 1): lanes (n, j).
  __m128 v[8];
  for (int n = 0; n < 7; ++n)
    v[n] = mergedRow(u, n, [](__m128 x, __m128 y) { return _mm_add_ps(x, y); });
  v[7] = _mm_setzero_ps();
  __m256 wxPair[4];
  for (int a = 0; a < 4; ++a) {
    const __m128 row = _mm_load_ps(wx[a]);
    wxPair[a] = _mm256_setr_m128(row, row);
  }
  __m256 pairs[4];  // rows n = 2 q (lanes 0..3) and 2 q + 1 (lanes 4..7) of w[n][j]
  for (int q = 0; q < 4; ++q) {
    const __m256 vv = _mm256_setr_m128(v[2 * q], v[2 * q + 1]);
    // v[n][a] broadcast over the j lanes of each half.
    pairs[q] = dot4v(_mm256_permute_ps(vv, 0x00), wxPair[0], _mm256_permute_ps(vv, 0x55), wxPair[1],
                     _mm256_permute_ps(vv, 0xaa), wxPair[2], _mm256_permute_ps(vv, 0xff), wxPair[3]);
  }
  antiDiagonalsAvx2(pairs, out.scaled);
}


// The AVX-512 kernel (x86-64 with AVX-512 F/DQ/VL: Intel since Skylake-SP, AMD since Zen 4): the
// control points are 4 vectors of 16 lanes, vector c holding layer c (lanes a + 4 b), and every
// stage's rows sit in the four 128-bit chunks of a vector. The arithmetic intrinsics are kernelScalar's
// operations on independent lanes, in its order; the shuffles only move values, and -0, exact
// for addition, fills the lanes a sum has no term for. So it gives kernelScalar's floats (tested).
ISOSPLINE_AVX512_BEGIN
[[ISOSPLINE_AVX512_TARGET]] inline __m512 dot4x16(__m512 w0, __m512 x0, __m512 w1, __m512 x1, __m512 w2,
                                                  __m512 x2, __m512 w3, __m512 x3) {
  const __m512 s01 = _mm512_add_ps(_mm512_mul_ps(w0, x0), _mm512_mul_ps(w1, x1));
  return _mm512_add_ps(_mm512_add_ps(s01, _mm512_mul_ps(w2, x2)), _mm512_mul_ps(w3, x3));
}

// The x stage on four rows (the chunks of v, lanes a): dot4 of v[n][a] and wx[a][j] into lanes j.
// (A function, not a lambda: a lambda does not inherit the target.)
[[ISOSPLINE_AVX512_TARGET]] inline __m512 xStage16(__m512 v, const __m512 (&wxChunks)[4]) {
  return dot4x16(_mm512_permute_ps(v, 0x00), wxChunks[0], _mm512_permute_ps(v, 0x55), wxChunks[1],
                 _mm512_permute_ps(v, 0xaa), wxChunks[2], _mm512_permute_ps(v, 0xff), wxChunks[3]);
}

// Lane m of the anti-diagonal sum's term n: element m - n of row n (rows 0..3 in the chunks of the
// first vector, 4..6 in those of the second), where 0 <= m - n <= 3.
struct AntiDiagonalPlacement16 {
  alignas(64) int index[7][16];
  uint16_t inside[7];
};
constexpr AntiDiagonalPlacement16 antiDiagonalPlacement16() {
  AntiDiagonalPlacement16 p{};
  for (int n = 0; n < 7; ++n) {
    p.inside[n] = 0;
    for (int lane = 0; lane < 16; ++lane) {
      const int j = lane - n;
      const bool in = j >= 0 && j <= 3;
      p.index[n][lane] = in ? 4 * (n % 4) + j : 0;
      if (in) p.inside[n] = uint16_t(p.inside[n] | (1u << lane));
    }
  }
  return p;
}
constexpr AntiDiagonalPlacement16 kAntiDiagonals16 = antiDiagonalPlacement16();

// Never inlined, as the baseline build never inlines it: in the AVX-512 compile of the callbacks
// (iso_geometry_kernels.h) it would go into the search, which then no longer inlines its own small
// helpers (docs/renderer.md, "Kernels per target").
[[ISOSPLINE_AVX512_TARGET, gnu::noinline]] void kernelAvx512(const float* bezier, const SegmentBlossoms& blossoms,
                                             float isoF, KernelOutput& out) {
  alignas(16) float weights[3][4][4];
  weightsAvx2(blossoms, weights, out);  // as kernelAvx2
  const auto& wx = weights[0];
  const auto& wy = weights[1];
  const auto& wz = weights[2];

  const __m512 iso16 = _mm512_set1_ps(isoF);
  __m512 p[4];
  __m512 maxLanes = _mm512_setzero_ps();
  for (int c = 0; c < 4; ++c) {
    p[c] = _mm512_sub_ps(_mm512_loadu_ps(bezier + 16 * c), iso16);
    maxLanes = _mm512_max_ps(_mm512_abs_ps(p[c]), maxLanes);  // NaN dropped, as kernelScalar's larger
  }
  // The largest of 16 non-NaN lanes, in any order (max is exact).
  const __m256 max8 = _mm256_max_ps(_mm512_castps512_ps256(maxLanes), _mm512_extractf32x8_ps(maxLanes, 1));
  __m128 max4 = _mm_max_ps(_mm256_castps256_ps128(max8), _mm256_extractf128_ps(max8, 1));
  max4 = _mm_max_ps(max4, _mm_movehl_ps(max4, max4));
  out.maxAbs = _mm_cvtss_f32(_mm_max_ss(max4, _mm_shuffle_ps(max4, max4, 1)));

  // z: t[l], lanes b a.
  __m512 t[4];
  for (int l = 0; l < 4; ++l)
    t[l] = dot4x16(_mm512_set1_ps(wz[0][l]), p[0], _mm512_set1_ps(wz[1][l]), p[1], _mm512_set1_ps(wz[2][l]), p[2],
                   _mm512_set1_ps(wz[3][l]), p[3]);
  // y: u[l], chunk k, lanes a: row b of t[l] (chunk b) in every chunk, times wy[b][k] in chunk k.
  __m512 wyChunks[4];
  for (int b = 0; b < 4; ++b)
    wyChunks[b] = _mm512_permutexvar_ps(_mm512_setr_epi32(0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3),
                                        _mm512_castps128_ps512(_mm_load_ps(wy[b])));
  __m512 u[4];
  for (int l = 0; l < 4; ++l)
    u[l] = dot4x16(wyChunks[0], _mm512_shuffle_f32x4(t[l], t[l], 0x00), wyChunks[1],
                   _mm512_shuffle_f32x4(t[l], t[l], 0x55), wyChunks[2], _mm512_shuffle_f32x4(t[l], t[l], 0xaa),
                   wyChunks[3], _mm512_shuffle_f32x4(t[l], t[l], 0xff));
  // Merge n = k + l (mergedRow's terms in increasing l): rows 0..3 in the chunks of `low`, 4..6 in
  // those of `high`; u[l] moved up (or down) by chunks, -0 shifted in.
  const __m512 negativeZero = _mm512_set1_ps(-0.0f);
  const __m512i u1 = _mm512_castps_si512(u[1]), u2 = _mm512_castps_si512(u[2]),
                u3 = _mm512_castps_si512(u[3]), nz = _mm512_castps_si512(negativeZero);
  const __m512 low = _mm512_add_ps(
      _mm512_add_ps(_mm512_add_ps(u[0], _mm512_castsi512_ps(_mm512_alignr_epi32(u1, nz, 12))),
                    _mm512_castsi512_ps(_mm512_alignr_epi32(u2, nz, 8))),
      _mm512_castsi512_ps(_mm512_alignr_epi32(u3, nz, 4)));
  const __m512 high = _mm512_add_ps(_mm512_add_ps(_mm512_castsi512_ps(_mm512_alignr_epi32(nz, u1, 12)),
                                                  _mm512_castsi512_ps(_mm512_alignr_epi32(nz, u2, 8))),
                                    _mm512_castsi512_ps(_mm512_alignr_epi32(nz, u3, 4)));
  // x: rows n, lanes j: v[n][a] over the chunk's lanes, times wx[a][0..3] in every chunk.
  __m512 wxChunks[4];
  for (int a = 0; a < 4; ++a) wxChunks[a] = _mm512_broadcast_f32x4(_mm_load_ps(wx[a]));
  const __m512 rows[2] = {xStage16(low, wxChunks), xStage16(high, wxChunks)};
  // Anti-diagonals in increasing n from -0, as antiDiagonalsAvx2.
  __m512 sums = negativeZero;
  for (int n = 0; n < 7; ++n) {
    const __m512i index = _mm512_load_si512(kAntiDiagonals16.index[n]);
    sums = _mm512_add_ps(sums, _mm512_mask_permutexvar_ps(negativeZero, kAntiDiagonals16.inside[n], index, rows[n / 4]));
  }
  // The widths signMasksAvx2 loads: 32 bytes, then 8.
  _mm256_storeu_ps(out.scaled, _mm512_castps512_ps256(sums));
  _mm_storel_pi(reinterpret_cast<__m64*>(out.scaled + 8), _mm512_extractf32x4_ps(sums, 2));
}
ISOSPLINE_AVX512_END
#endif


// The float pass and its bound E on |float / C(9, m) - r_m| for the double pass's r_m
// (docs/root_finding.md), and the upper bound on max |P - iso| (exact) it derives E from: false
// when the input is outside what the bound is derived for.
bool runFloatPass(const std::array<float, 64>& bezier, const SegmentBlossoms& blossoms, double iso,
                  KernelOutput& out, double& bound, double& maxDifference) {
  if (!(std::fabs(iso) <= kMaxMagnitude)) return false;  // also NaN
  const float isoF = static_cast<float>(iso);
  switch (floatPassIsa()) {
#ifdef ISOSPLINE_HAVE_AVX2_CLONE
    case SimdIsa::Avx512:
      kernelAvx512(bezier.data(), blossoms, isoF, out);
      break;
    case SimdIsa::Avx2:
      kernelAvx2(bezier.data(), blossoms, isoF, out);
      break;
#endif
#ifdef ISOSPLINE_HAVE_SSE2
    case SimdIsa::Sse2:
      kernelSse2(bezier.data(), blossoms, isoF, out);
      break;
#endif
    default:
      kernelScalar(bezier.data(), blossoms, isoF, out);
  }
  // S_x S_y S_z bounds sum |weight| of every normalised coefficient (the weights
  // C(3,j) C(3,k) C(3,l) / C(9,m) over j + k + l = m sum to 1); NaN when a column sum is > 2.
  const double sumWeights = out.columnSum[0] * out.columnSum[1] * out.columnSum[2] * (1 + 0x1p-40);
  // max |P - isoF| over the exact differences: the float ones are rounded by at most 2^-24.
  const double maxDiff = static_cast<double>(out.maxAbs) * (1 + 0x1p-22);
  if (!(maxDiff <= kMaxMagnitude && sumWeights <= 8)) return false;    // also NaN, infinities
  const double isoError = std::fabs(iso - static_cast<double>(isoF));  // exact (Sterbenz)
  // |float - double| <= S (kappa max |P - iso| + |iso - isoF|) + slack, with
  // max |P - iso| <= max |P - isoF| + |iso - isoF|; iso's float rounding shifts every control
  // point alike, so it enters once per unit of sum |weight|.
  bound = (sumWeights * (kRelativeBound * (maxDiff + isoError) + isoError) +
           kAbsoluteSlack * (1 + maxDiff)) *
          (1 + 0x1p-40);
  maxDifference = (maxDiff + isoError) * (1 + 0x1p-40);
  return true;
}

// C(9, m) with room for the rounding of C(9, m) E; two zeros pad it to three vectors of 4.
constexpr double kScaledBinom9[12] = {1 * (1 + 0x1p-40),  9 * (1 + 0x1p-40),   36 * (1 + 0x1p-40),
                                      84 * (1 + 0x1p-40), 126 * (1 + 0x1p-40), 126 * (1 + 0x1p-40),
                                      84 * (1 + 0x1p-40), 36 * (1 + 0x1p-40),  9 * (1 + 0x1p-40),
                                      1 * (1 + 0x1p-40),  0,                   0};

// The sign masks of the scaled coefficients against their bounds C(9, m) E.
void signMasks(const float (&scaled)[10], double bound, unsigned& above, unsigned& below) {
  above = below = 0;
  for (int m = 0; m < 10; ++m) {
    const double c = scaled[m], e = kScaledBinom9[m] * bound;
    above |= unsigned(c > e) << m;
    below |= unsigned(c < -e) << m;
  }
}

#ifdef ISOSPLINE_HAVE_AVX2_CLONE
// signMasks four coefficients a vector: the same products and comparisons, so the same masks.
[[gnu::target("avx2")]] void signMasksAvx2(const float (&scaled)[10], double bound, unsigned& above,
                                           unsigned& below) {
  // The loads match the widths of the kernel's stores (antiDiagonalsAvx2); m = 10, 11 are zeros.
  const __m256 first = _mm256_loadu_ps(scaled);
  const __m256d c[3] = {_mm256_cvtps_pd(_mm256_castps256_ps128(first)), _mm256_cvtps_pd(_mm256_extractf128_ps(first, 1)),
                        _mm256_cvtps_pd(_mm_castpd_ps(_mm_load_sd(reinterpret_cast<const double*>(scaled + 8))))};
  const __m256d b = _mm256_set1_pd(bound), sign = _mm256_set1_pd(-0.0);
  above = below = 0;
  for (int q = 0; q < 3; ++q) {
    const __m256d coeff = c[q];
    // C(9, m) E; the padding lanes (m = 10, 11) compare 0 with 0: neither bit.
    const __m256d limit = _mm256_mul_pd(_mm256_loadu_pd(kScaledBinom9 + 4 * q), b);
    above |= unsigned(_mm256_movemask_pd(_mm256_cmp_pd(coeff, limit, _CMP_GT_OQ))) << (4 * q);
    below |= unsigned(_mm256_movemask_pd(_mm256_cmp_pd(coeff, _mm256_xor_pd(limit, sign), _CMP_LT_OQ))) << (4 * q);
  }
  above &= (1u << 10) - 1;
  below &= (1u << 10) - 1;
}
#endif


FloatPassProof proveFloatPass(const std::array<float, 64>& bezier, const SegmentBlossoms& blossoms,
                              double iso, std::array<double, 10>& coefficients) {
  FloatPassProof proof;
  KernelOutput out;
  double bound, maxDifference;
  if (!runFloatPass(bezier, blossoms, iso, out, bound, maxDifference)) return proof;
  // Bit m: coefficient m clears the bound above, or below; NaN coefficients fail both.
  unsigned above, below;
#ifdef ISOSPLINE_HAVE_AVX2_CLONE
  if (runsAvx2Paths(floatPassIsa()))
    signMasksAvx2(out.scaled, bound, above, below);
  else
#endif
    signMasks(out.scaled, bound, above, below);
  constexpr unsigned all = (1u << 10) - 1;
  // With every coefficient clear of 0, a change of sign between m and m + 1 is a change of bit.
  const unsigned changes = (above ^ (above >> 1)) & (all >> 1);
  if (above == all || below == all) {
    proof.kind = FloatPassProof::Kind::NoRoot;
  } else if ((above | below) == all) {  // every sign known: one change, or several
    proof.kind = (changes & (changes - 1)) == 0 ? FloatPassProof::Kind::OneRoot : FloatPassProof::Kind::SeveralChanges;
    // Reciprocals will do: the root is certified on the patch, and the subdivision's margin
    // covers their rounding.
    constexpr double inverseBinom9[10] = {1, 1. / 9, 1. / 36, 1. / 84, 1. / 126, 1. / 126, 1. / 84, 1. / 36, 1. / 9, 1};
    for (int m = 0; m < 10; ++m) coefficients[std::size_t(m)] = double(out.scaled[m]) * inverseBinom9[m];
    proof.maxDifference = maxDifference;
    proof.coefficientBound = bound;
  }
  return proof;
}

}  // namespace
}  // namespace isospline::float_reject_kernel

#pragma GCC diagnostic pop
