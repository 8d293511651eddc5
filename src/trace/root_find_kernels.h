// Certified first root of a tricubic Bezier patch along a ray segment (docs/root_finding.md).
//
// 1. Per axis, the cubic Bernstein basis B_a(u) composed with the linear map
//    u(s) = u0 + s (u1 - u0) is a cubic in s; its degree-3 Bernstein coefficients are the blossom
//    values B_a[u0^(3-j), u1^j] (closed form below).
// 2. Contracting the 64 control points against the three 4x4 axis matrices gives the control net
//    Q_jkl of the patch on the segment's bounding sub-box; the segment is that sub-box's diagonal,
//    so by the Bernstein product formula B^3_j B^3_k B^3_l = C(3,j)C(3,k)C(3,l)/C(9,j+k+l)
//    B^9_{j+k+l} the degree-9 coefficients are r_m = sum_{j+k+l=m} C(3,j)C(3,k)C(3,l)/C(9,m) Q_jkl.
// 3. Variation diminishing: the number of roots in an interval is at most the number of sign
//    changes of its Bernstein coefficients. Subdivide (de Casteljau at 1/2) where they change sign
//    at least twice, front to back; prune where they do not change sign; once they change sign
//    exactly once there is exactly one root, found by a bracketed Newton-bisection.
// Most calls end at step 2 with coefficients of one strict sign; a float first pass with a
// rigorous error bound (float_reject.cpp) proves that for most of them before the double pass
// runs, without changing any result.
//
// This header holds the root finder's code for the files that compile it: root_find.cpp (the
// public functions of root_find.h, for the x86-64 baseline), iso_geometry.cpp (the cells' baseline
// callbacks), iso_geometry_avx2.cpp and iso_geometry_avx512.cpp (their AVX2 and AVX-512 compiles;
// core/cpu_features.h, KernelTarget). All of it has internal linkage
// (an unnamed namespace), so each file keeps its own copy compiled for its own target, and the
// functions that root_find.h declares are here under other names (beginCellSearch for
// beginFirstCrossingInCell, ...), which argument-dependent lookup cannot confuse with the public ones.
#pragma once

#include "isospline/core/cpu_features.h"
#include "isospline/core/lane_vectors.h"
#include "isospline/trace/float_reject.h"
#include "float_reject_kernels.h"

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

#include <algorithm>
#include <cfloat>
#include <cmath>

// A file that includes this header runs only some of these helpers.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"

namespace isospline::root_find_kernel {
namespace {


constexpr int kDegree = 9;
using Coeffs = std::array<double, kDegree + 1>;

// Deepest subdivision: 2^-30 of a segment of at most sqrt(3) voxels is ~1.6e-9 voxel, far below
// kMinIntervalVoxel, so this only bounds the work (and the stack) on degenerate input.
constexpr int kMaxDepth = 30;
// Intervals shorter than this (voxel units) are not subdivided further: an even number of sign
// changes inside is a tangent touch or a pair closer than 1e-6 voxel, which we may skip (100x
// below the 1e-4 voxel pairs we promise to separate).
constexpr double kMinIntervalVoxel = 1e-6;
// Newton-bisection halves the bracket at least every other step; 52 halvings exhaust a double, so
// this bound is reached only when the tolerance is below double resolution.
constexpr int kMaxRefineSteps = 100;

// Bernstein weights of the product B^3_j B^3_k B^3_l in the degree-9 basis.
constexpr double binom3[4] = {1, 3, 3, 1};
constexpr double binom9[10] = {1, 9, 36, 84, 126, 126, 84, 36, 9, 1};
constexpr double binom8[9] = {1, 8, 28, 56, 70, 56, 28, 8, 1};

// M[a][j]: degree-3 Bernstein coefficient j (in s) of B_a(u0 + s (u1 - u0)), the blossom
// B_a[u0^(3-j), u1^j]. With quadratic Bernstein b2_i (0 outside 0..2):
//   j=0: B_a(u0);  j=1: b2_{a-1}(u0) u1 + b2_a(u0) (1-u1);
//   j=2: b2_{a-1}(u1) u0 + b2_a(u1) (1-u0);  j=3: B_a(u1).
void axisBlossoms(double u0, double u1, double M[4][4]) {
  const double p = u0, pc = 1 - u0, q = u1, qc = 1 - u1;
  const double p2[4] = {pc * pc, 2 * p * pc, p * p, 0};
  const double q2[4] = {qc * qc, 2 * q * qc, q * q, 0};
  for (int a = 0; a < 4; ++a) {
    const double p2prev = a > 0 ? p2[a - 1] : 0, q2prev = a > 0 ? q2[a - 1] : 0;
    // Cubic Bernstein = b2_{a-1} x + b2_a (1 - x) on the diagonal.
    M[a][0] = p2prev * p + p2[a] * pc;
    M[a][1] = p2prev * q + p2[a] * qc;
    M[a][2] = q2prev * p + q2[a] * pc;
    M[a][3] = q2prev * q + q2[a] * qc;
  }
}

// Contracts x then y: T2[j + 4 (k + 4 c)] = sum_{a,b} Mx[a][j] My[b][k] (P_abc - iso), the control
// net of (patch - iso) on the sub-box in x and y, still in the patch's z basis.
[[gnu::always_inline]] inline void contractXY(const std::array<float, 64>& bezier, double iso,
                                              const double Mx[4][4], const double My[4][4],
                                              double t2[64]) {
  double t1[64];  // T1[j + 4 (b + 4 c)] = sum_a Mx[a][j] (P_abc - iso)
  for (int bc = 0; bc < 16; ++bc) {
    const float* p = &bezier[4 * bc];
    const double p0 = p[0] - iso, p1 = p[1] - iso, p2 = p[2] - iso, p3 = p[3] - iso;
    for (int j = 0; j < 4; ++j)
      t1[4 * bc + j] = Mx[0][j] * p0 + Mx[1][j] * p1 + Mx[2][j] * p2 + Mx[3][j] * p3;
  }
  for (int c = 0; c < 4; ++c) {
    const double* s = &t1[16 * c];
    for (int k = 0; k < 4; ++k)
      for (int j = 0; j < 4; ++j)
        t2[16 * c + 4 * k + j] =
            My[0][k] * s[j] + My[1][k] * s[4 + j] + My[2][k] * s[8 + j] + My[3][k] * s[12 + j];
  }
}

// The full sub-box control net Q[j + 4 (k + 4 l)] = sum_c Mz[c][l] T2[j + 4 (k + 4 c)].
void subBoxNet(const std::array<float, 64>& bezier, double iso, const double Mx[4][4],
               const double My[4][4], const double Mz[4][4], double q[64]) {
  double t2[64];
  contractXY(bezier, iso, Mx, My, t2);
  for (int l = 0; l < 4; ++l)
    for (int jk = 0; jk < 16; ++jk)
      q[16 * l + jk] = Mz[0][l] * t2[jk] + Mz[1][l] * t2[16 + jk] + Mz[2][l] * t2[32 + jk] +
                       Mz[3][l] * t2[48 + jk];
}

// The degree-9 coefficients of (patch - iso) along the segment, the diagonal of its sub-box:
// r_m = sum_{j+k+l=m} C(3,j) C(3,k) C(3,l) / C(9,m) Q_jkl, without forming Q. The x-y indices
// merge first into n = j + k (weights C(3,j) C(3,k)), so z contracts 7 rows instead of 16.
// The float pass (float_reject.cpp) bounds its distance from exactly these operations: keep its
// rounding count (kDoubleRoundings there) in step when changing them.
[[gnu::always_inline]] inline Coeffs segmentCoefficientsBody(const std::array<float, 64>& bezier,
                                                            const SegmentBlossoms& blossoms,
                                                            double iso) {
  const auto& M = blossoms.m;
  double t2[64];
  contractXY(bezier, iso, M[0], M[1], t2);
  double merged[7][4] = {};  // [j + k][c]
  for (int c = 0; c < 4; ++c)
    for (int k = 0; k < 4; ++k)
      for (int j = 0; j < 4; ++j) merged[j + k][c] += binom3[j] * binom3[k] * t2[16 * c + 4 * k + j];
  Coeffs r{};
  for (int n = 0; n < 7; ++n)
    for (int l = 0; l < 4; ++l)
      r[n + l] += binom3[l] * (M[2][0][l] * merged[n][0] + M[2][1][l] * merged[n][1] + M[2][2][l] * merged[n][2] +
                               M[2][3][l] * merged[n][3]);
  for (int m = 0; m <= kDegree; ++m) r[m] *= 1.0 / binom9[m];  // constant-folded reciprocals
  return r;
}

// The body compiled twice: for the x86-64 baseline (SSE2, 2 doubles a vector) and for AVX2 (4),
// chosen with the float pass's ISA (float_reject.h). GCC vectorises across the independent
// outputs of each stage and never reorders a sum, and -ffp-contract=off (CMakeLists.txt) keeps
// it from fusing, so both give the same doubles (tested).
Coeffs segmentCoefficientsBaseline(const std::array<float, 64>& bezier,
                                   const SegmentBlossoms& blossoms, double iso) {
  return segmentCoefficientsBody(bezier, blossoms, iso);
}

#if (defined(__x86_64__) || defined(__i386__)) && (defined(__GNUC__) || defined(__clang__))
[[gnu::target("avx2")]] Coeffs segmentCoefficientsAvx2(const std::array<float, 64>& bezier,
                                                       const SegmentBlossoms& blossoms,
                                                       double iso) {
  return segmentCoefficientsBody(bezier, blossoms, iso);
}
#define ISOSPLINE_SEGMENT_AVX2 1
#endif

Coeffs segmentCoefficients(const std::array<float, 64>& bezier, const SegmentBlossoms& blossoms,
                           double iso) {
#ifdef ISOSPLINE_SEGMENT_AVX2
  if (runsAvx2Paths(floatPassIsa())) return segmentCoefficientsAvx2(bezier, blossoms, iso);
#endif
  return segmentCoefficientsBaseline(bezier, blossoms, iso);
}

// Bernstein sign variations, zeros skipped; c[0] must be non-zero. Stops counting at 2.
int signVariations(const Coeffs& c) {
  int changes = 0;
  bool negative = c[0] < 0;
  for (int i = 1; i <= kDegree; ++i) {
    if (c[i] == 0) continue;
    const bool n = c[i] < 0;
    if (n != negative) {
      if (++changes == 2) return 2;
      negative = n;
    }
  }
  return changes;
}

// de Casteljau at 1/2: left and right halves' coefficients. Unrolled so that the triangle stays in
// registers: kept in memory, each level's overlapping vector loads of w[i] and w[i + 1] waited on
// the stores of the level before (a failed store-to-load forwarding per pair, visible in `perf
// annotate` once the float subdivision ran it for 5% of ml64's visits). The same operations.
[[gnu::always_inline]] inline void splitHalf(const Coeffs& c, Coeffs& left, Coeffs& right) {
  double w[kDegree + 1];
#pragma GCC unroll 10
  for (int i = 0; i <= kDegree; ++i) w[i] = c[std::size_t(i)];
  left[0] = w[0];
  right[kDegree] = w[kDegree];
#pragma GCC unroll 9
  for (int level = 1; level <= kDegree; ++level) {
#pragma GCC unroll 9
    for (int i = 0; i <= kDegree - level; ++i) w[i] = 0.5 * (w[i] + w[i + 1]);
    left[std::size_t(level)] = w[0];
    right[std::size_t(kDegree - level)] = w[kDegree - level];
  }
}

// The degree-9 Bernstein polynomial at x as a polynomial in x / (1 - x) for x <= 1/2, and in
// (1 - x) / x on the mirrored coefficients above, so the variable stays in [0, 1] (each term then
// sees no more roundings than in de Casteljau's scheme, whose error bound holds, at a third of its
// 135 flops), times the ninth power of the factor taken out.
struct SumPoint {
  bool mirrored;
  double near;              // the factor whose power multiplies the sum: 1 - x, or x mirrored
  double r, r2, r4, r8;     // the sum's variable and its powers
  double near8;
};
inline SumPoint sumPoint(double x) {
  SumPoint p;
  p.mirrored = x > 0.5;
  p.near = p.mirrored ? x : 1 - x;
  p.r = (p.mirrored ? 1 - x : x) / p.near;
  p.r2 = p.r * p.r, p.r4 = p.r2 * p.r2, p.r8 = p.r4 * p.r4;
  const double near2 = p.near * p.near, near4 = near2 * near2;
  p.near8 = near4 * near4;
  return p;
}
// sum_{m <= 9} a_m r^m by Estrin's scheme: pairs, then r^2, r^4 and r^8 (a chain of 4
// multiply-adds where Horner's has 9; the refinement's steps are latency-bound, and this cut a
// hit's root finding from 232 to 208 ns).
inline double estrinTen(const double (&a)[kDegree + 1], const SumPoint& p) {
  const double r = p.r;
  return ((a[0] + a[1] * r) + (a[2] + a[3] * r) * p.r2) + ((a[4] + a[5] * r) + (a[6] + a[7] * r) * p.r2) * p.r4 +
         (a[8] + a[9] * r) * p.r8;
}
// Coefficient m as the sum sees it: mirrored points read c backwards.
inline double sumCoefficient(const Coeffs& c, const SumPoint& p, int m) { return p.mirrored ? c[kDegree - m] : c[m]; }

// The value at x.
double evalValue(const Coeffs& c, double x) {
  const SumPoint p = sumPoint(x);
  double a[kDegree + 1];
  for (int m = 0; m <= kDegree; ++m) a[m] = sumCoefficient(c, p, m) * binom9[m];
  return estrinTen(a, p) * p.near8 * p.near;
}

// Value and derivative (per unit of the local parameter); the derivative is
// 9 sum (c[m+1] - c[m]) B^8_m, summed alike.
void evalWithDerivative(const Coeffs& c, double x, double& value, double& derivative) {
  const SumPoint p = sumPoint(x);
  double a[kDegree + 1], e[kDegree];
  for (int m = 0; m <= kDegree; ++m) a[m] = sumCoefficient(c, p, m) * binom9[m];
  for (int m = 0; m < kDegree; ++m) e[m] = (sumCoefficient(c, p, m + 1) - sumCoefficient(c, p, m)) * binom8[m];
  const double r = p.r;
  const double dv = ((e[0] + e[1] * r) + (e[2] + e[3] * r) * p.r2) + ((e[4] + e[5] * r) + (e[6] + e[7] * r) * p.r2) * p.r4 +
                    e[8] * p.r8;
  value = estrinTen(a, p) * p.near8 * p.near;
  // Mirroring s -> 1 - s flips the derivative's sign.
  derivative = (p.mirrored ? -kDegree : kDegree) * dv * p.near8;
}

// The refinement's first point: where the control polygon (m / 9, c[m]) first crosses zero, at
// the first m + 1 whose coefficient is non-zero and of the sign opposite to c[0]. The polygon
// converges to the polynomial under subdivision, and it lies nearer the root than the chord of the
// end values (regula falsi), which the refinement started from before: ml64 and head-bone took
// about one Newton step fewer a root. 1/2 where the crossing is not inside (0, 1).
double controlPolygonCrossing(const Coeffs& c) {
  const bool negativeAtLo = c[0] < 0;
  double before = c[0], after = c[kDegree];
  int index = 0;
  for (int m = 0; m < kDegree; ++m) {
    const double next = c[m + 1];
    if (next != 0 && (next < 0) != negativeAtLo) {
      before = c[m], after = next, index = m;
      break;
    }
  }
  const double x = (double(index) + before / (before - after)) / kDegree;
  return x > 0 && x < 1 ? x : 0.5;
}

// The single sign change of c on [0, 1] (c[0] != 0, the sign of c differs at the far end or c has
// exactly one variation), to within `tol` in the local parameter. Newton steps inside the bracket,
// bisection when Newton leaves it; a Newton step shorter than tol/2 is lengthened to tol/2 so that
// the next evaluation closes the bracket on the far side of the root.
// With `certifiedLater` (a float-pass root, whose point the patch certifies: settle) the bracket
// need not close: a Newton step shorter than tol/2 that stays inside it ends the refinement at its
// end point, whose distance from the root is of the order of the step squared (Newton's quadratic
// convergence), and the certification checks the point anyway. That saves the closing evaluation,
// one of about four.
double refineRoot(const Coeffs& c, double tol, bool certifiedLater, RootStats& stats) {
  const bool negativeAtLo = c[0] < 0;
  double lo = 0, hi = 1;
  double x = controlPolygonCrossing(c);
  const double minStep = 0.5 * tol;
  for (int step = 0; step < kMaxRefineSteps; ++step) {
    double f, df;
    evalWithDerivative(c, x, f, df);
    ++stats.refineSteps;
    ++stats.iterations;
    if (f == 0) return x;
    if ((f < 0) == negativeAtLo)
      lo = x;
    else
      hi = x;
    if (hi - lo <= tol) break;
    double next = x - f / df;
    const bool shortStep = std::abs(next - x) < minStep;
    if (certifiedLater && shortStep && next > lo && next < hi) return next;
    if (shortStep) next = x + (next >= x ? minStep : -minStep);
    if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);  // also catches df == 0 and NaN
    x = next;
  }
  return 0.5 * (lo + hi);
}

struct Interval {
  Coeffs c;
  double a, b;  // in s
  int depth;
};

// De Casteljau's halves of `iv` (popped already) onto the stack, the right one first, so that the
// left one is searched next: front to back.
inline void pushHalves(const Interval& iv, Interval* stack, int& top) {
  Interval& right = stack[top++];
  Interval& left = stack[top++];
  splitHalf(iv.c, left.c, right.c);
  const double mid = iv.a + 0.5 * (iv.b - iv.a);
  left.a = iv.a;
  left.b = mid;
  right.a = mid;
  right.b = iv.b;
  left.depth = right.depth = iv.depth + 1;
}


#ifdef ISOSPLINE_SEGMENT_AVX2
// clipToBox on four lanes: per axis a lane parallel to the slab (d == 0, also -0) is kept only
// inside it and leaves near and far alone; the others divide, are dropped on NaN, order the two
// face parameters and narrow near and far with std::max's and std::min's selects (the first
// argument unless the second compares greater, resp. less). The same operations as clipToBox,
// so the same bits.
[[gnu::target("avx2")]] unsigned clipToCellAvx2(const Vec3* o, const Vec3* d, int count, const Vec3& cellOrigin,
                                                double* t0, double* t1) {
  // Lanes beyond count repeat the last ray (and are masked off).
  const int i1 = std::min(1, count - 1), i2 = std::min(2, count - 1), i3 = std::min(3, count - 1);
  const Vec3* lo[4] = {&o[0], &o[i1], &o[i2], &o[i3]};
  const Vec3* ld[4] = {&d[0], &d[i1], &d[i2], &d[i3]};
  __m256d near = _mm256_setr_pd(t0[0], t0[i1], t0[i2], t0[i3]);
  __m256d far = _mm256_setr_pd(t1[0], t1[i1], t1[i2], t1[i3]);
  __m256d ok = _mm256_castsi256_pd(_mm256_set1_epi64x(-1));
  const __m256d zero = _mm256_setzero_pd();
  for (int axis = 0; axis < 3; ++axis) {
    const __m256d oa = _mm256_setr_pd((*lo[0])[axis], (*lo[1])[axis], (*lo[2])[axis], (*lo[3])[axis]);
    const __m256d da = _mm256_setr_pd((*ld[0])[axis], (*ld[1])[axis], (*ld[2])[axis], (*ld[3])[axis]);
    const double faceLo = cellOrigin[axis], faceHi = cellOrigin[axis] + 1;
    const __m256d low = _mm256_set1_pd(faceLo), high = _mm256_set1_pd(faceHi);
    const __m256d parallel = _mm256_cmp_pd(da, zero, _CMP_EQ_OQ);
    const __m256d insideSlab = _mm256_and_pd(_mm256_cmp_pd(oa, low, _CMP_GE_OQ), _mm256_cmp_pd(oa, high, _CMP_LE_OQ));
    __m256d tLo = _mm256_div_pd(_mm256_sub_pd(low, oa), da), tHi = _mm256_div_pd(_mm256_sub_pd(high, oa), da);
    const __m256d isNan = _mm256_or_pd(_mm256_cmp_pd(tLo, tLo, _CMP_UNORD_Q), _mm256_cmp_pd(tHi, tHi, _CMP_UNORD_Q));
    // Parallel lanes: inside the slab; the others: no NaN.
    ok = _mm256_and_pd(ok, _mm256_blendv_pd(_mm256_xor_pd(isNan, _mm256_castsi256_pd(_mm256_set1_epi64x(-1))),
                                            insideSlab, parallel));
    const __m256d swap = _mm256_cmp_pd(tLo, tHi, _CMP_GT_OQ);
    const __m256d first = _mm256_blendv_pd(tLo, tHi, swap), second = _mm256_blendv_pd(tHi, tLo, swap);
    // std::max(near, first): near unless near < first; std::min(far, second): far unless second < far.
    const __m256d narrowedNear = _mm256_blendv_pd(near, first, _mm256_cmp_pd(near, first, _CMP_LT_OQ));
    const __m256d narrowedFar = _mm256_blendv_pd(far, second, _mm256_cmp_pd(second, far, _CMP_LT_OQ));
    near = _mm256_blendv_pd(narrowedNear, near, parallel);
    far = _mm256_blendv_pd(narrowedFar, far, parallel);
  }
  ok = _mm256_and_pd(ok, _mm256_cmp_pd(near, far, _CMP_LE_OQ));
  alignas(32) double n[4], f[4];
  _mm256_store_pd(n, near);
  _mm256_store_pd(f, far);
  for (int l = 0; l < count; ++l) t0[l] = n[l], t1[l] = f[l];
  return unsigned(_mm256_movemask_pd(ok)) & ((1u << count) - 1);
}

ISOSPLINE_AVX512_BEGIN
// clipToCellAvx2's operations on eight lanes of a 16-ray packet (`rays` at the first of them,
// components 16 apart), masks for its blends; lanes outside `lanes` load zeros and are dropped.
[[ISOSPLINE_AVX512_TARGET]] unsigned clipToCellEightAvx512(
    const double* rays, unsigned lanes, const Vec3& cellOrigin, const float* tnear, const float* tfar, double* t0,
    double* t1) {
  const __mmask8 active = __mmask8(lanes);
  __m512d near = _mm512_cvtps_pd(_mm256_maskz_loadu_ps(active, tnear));
  __m512d far = _mm512_cvtps_pd(_mm256_maskz_loadu_ps(active, tfar));
  __mmask8 ok = active;
  const __m512d zero = _mm512_setzero_pd();
  for (int axis = 0; axis < 3; ++axis) {
    const __m512d oa = _mm512_maskz_loadu_pd(active, rays + 16 * axis);
    const __m512d da = _mm512_maskz_loadu_pd(active, rays + 16 * (3 + axis));
    const double faceLo = cellOrigin[axis], faceHi = cellOrigin[axis] + 1;
    const __m512d low = _mm512_set1_pd(faceLo), high = _mm512_set1_pd(faceHi);
    const __mmask8 parallel = _mm512_cmp_pd_mask(da, zero, _CMP_EQ_OQ);
    const __mmask8 insideSlab = _mm512_cmp_pd_mask(oa, low, _CMP_GE_OQ) & _mm512_cmp_pd_mask(oa, high, _CMP_LE_OQ);
    const __m512d tLo = _mm512_div_pd(_mm512_sub_pd(low, oa), da), tHi = _mm512_div_pd(_mm512_sub_pd(high, oa), da);
    const __mmask8 isNan = _mm512_cmp_pd_mask(tLo, tLo, _CMP_UNORD_Q) | _mm512_cmp_pd_mask(tHi, tHi, _CMP_UNORD_Q);
    // Parallel lanes: inside the slab; the others: no NaN.
    ok &= __mmask8((parallel & insideSlab) | (~parallel & ~isNan));
    const __mmask8 swap = _mm512_cmp_pd_mask(tLo, tHi, _CMP_GT_OQ);
    const __m512d first = _mm512_mask_blend_pd(swap, tLo, tHi), second = _mm512_mask_blend_pd(swap, tHi, tLo);
    // std::max(near, first): near unless near < first; std::min(far, second): far unless second < far;
    // parallel lanes keep both.
    near = _mm512_mask_blend_pd(__mmask8(_mm512_cmp_pd_mask(near, first, _CMP_LT_OQ) & ~parallel), near, first);
    far = _mm512_mask_blend_pd(__mmask8(_mm512_cmp_pd_mask(second, far, _CMP_LT_OQ) & ~parallel), far, second);
  }
  ok &= _mm512_cmp_pd_mask(near, far, _CMP_LE_OQ);
  _mm512_storeu_pd(t0, near);
  _mm512_storeu_pd(t1, far);
  return ok;
}
ISOSPLINE_AVX512_END
#endif

#ifdef ISOSPLINE_SEGMENT_AVX2
// axisBlossoms with one row M[a][0..3] per AVX2 vector: lanes j see the factors
// (p, q, p, q) and (pc, qc, pc, qc), weighted by the quadratics at u0 (lanes 0, 1) or u1 (2, 3).
// Every lane performs axisBlossoms' operations on its values, the zero terms of rows 0 and 3
// included, so the rows are its bits (tested).
[[gnu::target("avx2"), gnu::always_inline]] inline void axisBlossomsAvx2(double u0, double u1, double M[4][4]) {
  const __m256d one = _mm256_set1_pd(1.0), two = _mm256_set1_pd(2.0), zero = _mm256_setzero_pd();
  const __m256d ends = _mm256_setr_pd(u0, u0, u1, u1);  // the quadratics' argument per lane
  const __m256d endsC = _mm256_sub_pd(one, ends);
  const __m256d factor = _mm256_setr_pd(u0, u1, u0, u1), factorC = _mm256_sub_pd(one, factor);
  // b2_0, b2_1, b2_2 at each lane's end: pc pc, 2 p pc, p p.
  const __m256d quadratic[5] = {zero, _mm256_mul_pd(endsC, endsC),
                                _mm256_mul_pd(_mm256_mul_pd(two, ends), endsC),
                                _mm256_mul_pd(ends, ends), zero};
  for (int a = 0; a < 4; ++a)
    _mm256_storeu_pd(M[a], _mm256_add_pd(_mm256_mul_pd(quadratic[a], factor),
                                         _mm256_mul_pd(quadratic[a + 1], factorC)));
}

// The three axes' blossoms in one call (the per-axis function inlined).
[[gnu::target("avx2")]] void blossomsAvx2(const double (&u0)[3], const double (&u1)[3], SegmentBlossoms& blossoms) {
  for (int axis = 0; axis < 3; ++axis) axisBlossomsAvx2(u0[axis], u1[axis], blossoms.m[axis]);
}
#endif

// The segment's ends in the cell's local coordinates, per axis.
struct SegmentEnds {
  double u0[3], u1[3];
};
SegmentEnds segmentEnds(const Vec3& cellOrigin, const Vec3& o, const Vec3& d, double t0, double t1) {
  SegmentEnds ends;
  for (int axis = 0; axis < 3; ++axis) {
    const double base = o[axis] - cellOrigin[axis];
    ends.u0[axis] = base + t0 * d[axis];
    ends.u1[axis] = base + t1 * d[axis];
  }
  return ends;
}

// Always inline: in the AVX2 and AVX-512 compiles of the callbacks (iso_geometry_kernels.h) the
// AVX2 helper inlines into it, and it grew past GCC's max-inline-insns-auto and stayed a call in
// each of its callers, as it never does in the baseline build (docs/renderer.md, "Kernels per
// target").
[[gnu::always_inline]] inline SegmentBlossoms blossomsOf(const double (&u0)[3], const double (&u1)[3]) {
  SegmentBlossoms blossoms;
#ifdef ISOSPLINE_SEGMENT_AVX2
  if (runsAvx2Paths(floatPassIsa())) {
    blossomsAvx2(u0, u1, blossoms);
    return blossoms;
  }
#endif
  for (int axis = 0; axis < 3; ++axis) axisBlossoms(u0[axis], u1[axis], blossoms.m[axis]);
  return blossoms;
}

unsigned clipLanesToCell16(const double* rays, unsigned lanes, const Vec3& cellOrigin, const float* tnear,
                           const float* tfar, double* t0, double* t1) {
#ifdef ISOSPLINE_SEGMENT_AVX2
  if (floatPassIsa() == SimdIsa::Avx512)
    return byHalves(lanes, [&](unsigned first, unsigned eight) {
      return clipToCellEightAvx512(rays + first, eight, cellOrigin, tnear + first, tfar + first, t0 + first, t1 + first);
    });
#endif
  return byLane(lanes, [&](unsigned l) {
    t0[l] = tnear[l];
    t1[l] = tfar[l];
    return clipToCell(laneOrigin(rays, l, 16), laneDirection(rays, l, 16), cellOrigin, t0[l], t1[l]);
  });
}

unsigned clipLanesToCell(const Vec3* o, const Vec3* d, int count, const Vec3& cellOrigin, double* t0, double* t1) {
#ifdef ISOSPLINE_SEGMENT_AVX2
  if (runsAvx2Paths(floatPassIsa())) return clipToCellAvx2(o, d, count, cellOrigin, t0, t1);
#endif
  unsigned meets = 0;
  for (int l = 0; l < count; ++l) meets |= unsigned(clipToCell(o[l], d[l], cellOrigin, t0[l], t1[l])) << l;
  return meets;
}


// |dt| <= max(tolerance / |d|, 2 ulp of t); 2 DBL_EPSILON |t| bounds 2 ulp from above.
double toleranceT(double dLength, double t0, double t1) {
  return std::max(dLength > 0 ? kRootToleranceVoxel / dLength : 0.0,
                  2 * DBL_EPSILON * std::max(std::abs(t0), std::abs(t1)));
}

// The double pass: everything after the blossoms (steps 3-7 of docs/root_finding.md), up to the
// refinement of the interval with one sign change, which is left pending.
// `out` is written in place (root_find.h, the out form of beginFirstCrossingInCell).
void doublePass(const std::array<float, 64>& bezier, const SegmentBlossoms& blossoms, double dLength, double t0,
                double t1, double iso, RootStats& stats, RootSearch& out) {
  out.clear();
  const Coeffs r = segmentCoefficients(bezier, blossoms, iso);
  for (double v : r)
    if (!std::isfinite(v)) return;
  // Early out: coefficients of one strict sign bound a polynomial without a root on the segment
  // (the common case for a ray through an active cell that misses the surface).
  if (r[0] != 0 && r[kDegree] != 0 && signVariations(r) == 0) {
    ++stats.earlyOuts;
    return;
  }

  const double segmentT = t1 - t0;
  const double segmentVoxels = segmentT * dLength;
  const double tolT = toleranceT(dLength, t0, t1);
  auto found = [&](double s) {
    ++stats.roots;
    out.root = segmentPoint(t0, t1, segmentT, s);
  };

  // Front-to-back depth-first subdivision with a fixed stack: each split pushes the right half,
  // then continues with the left, so at most kMaxDepth + 1 intervals wait at once.
  Interval stack[kMaxDepth + 2];
  int top = 0;
  stack[top++] = {r, 0.0, 1.0, 0};
  while (top > 0) {
    const Interval iv = stack[--top];
    ++stats.iterations;
    if (iv.c[0] == 0) return found(iv.a);  // f = iso exactly at the interval's start
    const int variations = signVariations(iv.c);
    if (variations == 0) {
      if (iv.c[kDegree] == 0) return found(iv.b);
      continue;  // no root in this interval
    }
    const double widthS = iv.b - iv.a;
    const bool endsBracket = iv.c[kDegree] == 0 || ((iv.c[0] < 0) != (iv.c[kDegree] < 0));
    const bool atFloor = iv.depth >= kMaxDepth || widthS * segmentVoxels < kMinIntervalVoxel;
    if (variations == 1 || atFloor) {
      if (variations >= 2 && !endsBracket)
        continue;  // tangent touch or sub-floor pair: may be skipped
      const double widthT = widthS * segmentT;
      if (!(widthT > tolT)) return found(iv.a + 0.5 * widthS);
      // refinePendingRoots counts the root.
      PendingRoot& pending = out.pending.emplace();
      pending.coefficients = iv.c;
      pending.tolerance = tolT / widthT;
      pending.start = iv.a;
      pending.width = widthS;
      pending.t0 = t0;
      pending.t1 = t1;
      pending.segment = segmentT;
      pending.patch = nullptr;  // the double pass's own interval: nothing to certify
      return;
    }
    pushHalves(iv, stack, top);
    ++stats.subdivisions;
  }
}


#ifdef ISOSPLINE_SEGMENT_AVX2
// lo + hi x, unfused (a function: a lambda in a target("avx2") function does not inherit the target).
[[gnu::target("avx2")]] inline __m256d plusTimes(__m256d lo, __m256d hi, __m256d x) {
  return _mm256_add_pd(lo, _mm256_mul_pd(hi, x));
}

// refineRoot on four intervals at once, one per AVX2 lane (lanes >= count repeat the last one and
// are discarded). Each lane runs refineRoot's operations in its order: the same IEEE additions,
// multiplications and divisions, no fused multiply-add, and every branch a per-lane select, so
// each lane's result is refineRoot's bits; a lane stops where refineRoot would return.
// The state of four lanes, set up by beginLanes and advanced one Newton step by stepLanes; two of
// them step in one loop (refineEightRoots), so that the CPU overlaps their chains of dependent
// operations: a packet callback often has 5 to 8 roots pending (on ml64 at 1024^2, 32 k of the
// 85 k callbacks with any), which took two four-lane refinements one after the other.
// sumPoint per lane (mirrored: a mask).
struct LanePoint {
  __m256d mirrored, near, r, r2, r4, r8, near8;
};
[[gnu::target("avx2"), gnu::always_inline]] inline LanePoint lanePoint(__m256d x) {
  LanePoint p;
  p.mirrored = _mm256_cmp_pd(x, _mm256_set1_pd(0.5), _CMP_GT_OQ);
  const __m256d oneMinusX = _mm256_sub_pd(_mm256_set1_pd(1.0), x);
  p.near = _mm256_blendv_pd(oneMinusX, x, p.mirrored);
  p.r = _mm256_div_pd(_mm256_blendv_pd(x, oneMinusX, p.mirrored), p.near);
  p.r2 = _mm256_mul_pd(p.r, p.r), p.r4 = _mm256_mul_pd(p.r2, p.r2), p.r8 = _mm256_mul_pd(p.r4, p.r4);
  const __m256d near2 = _mm256_mul_pd(p.near, p.near), near4 = _mm256_mul_pd(near2, near2);
  p.near8 = _mm256_mul_pd(near4, near4);
  return p;
}
// estrinTen per lane.
[[gnu::target("avx2"), gnu::always_inline]] inline __m256d estrinTenLanes(const __m256d (&a)[kDegree + 1],
                                                                          const LanePoint& p) {
  return plusTimes(plusTimes(plusTimes(plusTimes(a[0], a[1], p.r), plusTimes(a[2], a[3], p.r), p.r2),
                             plusTimes(plusTimes(a[4], a[5], p.r), plusTimes(a[6], a[7], p.r), p.r2), p.r4),
                   plusTimes(a[8], a[9], p.r), p.r8);
}

struct FourLanes {
  __m256d c[kDegree + 1];
  __m256d tol, minStep, negativeAtLo, certifiedLater;
  __m256d lo, hi, x, active, result;
  const PendingRoot* p[4];
};

[[gnu::target("avx2"), gnu::always_inline]] inline void beginLanes(const PendingRoot* const* in, int count, FourLanes& s) {
  // The lanes' intervals, gathered in registers (a vector load of four scalar stores would wait
  // for them to retire).
  const PendingRoot* p[4] = {in[0], in[std::min(1, count - 1)], in[std::min(2, count - 1)], in[std::min(3, count - 1)]};
  for (int l = 0; l < 4; ++l) s.p[l] = p[l];
  auto& c = s.c;
  for (int m = 0; m <= kDegree; ++m) {
    const auto i = std::size_t(m);
    c[m] = _mm256_setr_pd(p[0]->coefficients[i], p[1]->coefficients[i], p[2]->coefficients[i], p[3]->coefficients[i]);
  }
  s.tol = _mm256_setr_pd(p[0]->tolerance, p[1]->tolerance, p[2]->tolerance, p[3]->tolerance);
  const __m256d zero = _mm256_setzero_pd(), one = _mm256_set1_pd(1.0), half = _mm256_set1_pd(0.5);
  const __m256d negativeAtLo = _mm256_cmp_pd(c[0], zero, _CMP_LT_OQ);
  s.negativeAtLo = negativeAtLo;
  s.lo = zero;
  s.hi = one;
  // controlPolygonCrossing per lane: the first crossing's pair selected by blends, then its
  // operations.
  __m256d before = c[0], after = c[kDegree], index = zero, found = zero;
  for (int m = 0; m < kDegree; ++m) {
    const __m256d next = c[m + 1];
    const __m256d opposite = _mm256_xor_pd(_mm256_cmp_pd(next, zero, _CMP_LT_OQ), negativeAtLo);
    const __m256d crossing = _mm256_andnot_pd(found, _mm256_and_pd(opposite, _mm256_cmp_pd(next, zero, _CMP_NEQ_UQ)));
    before = _mm256_blendv_pd(before, c[m], crossing);
    after = _mm256_blendv_pd(after, next, crossing);
    index = _mm256_blendv_pd(index, _mm256_set1_pd(double(m)), crossing);
    found = _mm256_or_pd(found, crossing);
  }
  __m256d x = _mm256_div_pd(_mm256_add_pd(index, _mm256_div_pd(before, _mm256_sub_pd(before, after))),
                            _mm256_set1_pd(double(kDegree)));
  s.x = _mm256_blendv_pd(half, x, _mm256_and_pd(_mm256_cmp_pd(x, zero, _CMP_GT_OQ), _mm256_cmp_pd(x, one, _CMP_LT_OQ)));
  s.minStep = _mm256_mul_pd(half, s.tol);
  // refineRoot's certifiedLater, per lane: a float-pass root (its patch set).
  s.certifiedLater = _mm256_castsi256_pd(_mm256_setr_epi64x(p[0]->patch ? -1 : 0, p[1]->patch ? -1 : 0,
                                                            p[2]->patch ? -1 : 0, p[3]->patch ? -1 : 0));
  // Lanes 0 .. count - 1 run (the padding lanes start finished).
  s.active = _mm256_castsi256_pd(_mm256_set_epi64x(count > 3 ? -1 : 0, count > 2 ? -1 : 0, count > 1 ? -1 : 0, -1));
  s.result = zero;
}

// One step of refineRoot's loop on the active lanes; steps[l] counts lane l's evaluations.
[[gnu::target("avx2"), gnu::always_inline]] inline void stepLanes(FourLanes& s, uint64_t* steps) {
  const __m256d zero = _mm256_setzero_pd(), half = _mm256_set1_pd(0.5);
  const __m256d signBit = _mm256_set1_pd(-0.0);
  const auto& c = s.c;
  const __m256d x = s.x, tol = s.tol, minStep = s.minStep;
  __m256d active = s.active, result = s.result, lo = s.lo, hi = s.hi;
  // evalWithDerivative, per lane: the same operations in the same order.
  const LanePoint p = lanePoint(x);
  __m256d coeff[kDegree + 1];  // sumCoefficient: mirrored lanes read c backwards
  for (int m = 0; m <= kDegree; ++m) coeff[m] = _mm256_blendv_pd(c[m], c[kDegree - m], p.mirrored);
  __m256d a[kDegree + 1], e[kDegree];
  for (int m = 0; m <= kDegree; ++m) a[m] = _mm256_mul_pd(coeff[m], _mm256_set1_pd(binom9[m]));
  for (int m = 0; m < kDegree; ++m) e[m] = _mm256_mul_pd(_mm256_sub_pd(coeff[m + 1], coeff[m]), _mm256_set1_pd(binom8[m]));
  const __m256d ratio = p.r, r2 = p.r2, r4 = p.r4, r8 = p.r8, near8 = p.near8;
  const __m256d dv = plusTimes(plusTimes(plusTimes(plusTimes(e[0], e[1], ratio), plusTimes(e[2], e[3], ratio), r2),
                                         plusTimes(plusTimes(e[4], e[5], ratio), plusTimes(e[6], e[7], ratio), r2), r4),
                               e[8], r8);
  const __m256d f = _mm256_mul_pd(_mm256_mul_pd(estrinTenLanes(a, p), near8), p.near);
  const __m256d mirrored = p.mirrored;
  const __m256d degree = _mm256_blendv_pd(_mm256_set1_pd(double(kDegree)), _mm256_set1_pd(-double(kDegree)), mirrored);
  const __m256d df = _mm256_mul_pd(_mm256_mul_pd(degree, dv), near8);
  const int counted = _mm256_movemask_pd(active);
  for (int l = 0; l < 4; ++l) steps[l] += (counted >> l) & 1;
  // f == 0: the root is x.
  const __m256d exact = _mm256_and_pd(active, _mm256_cmp_pd(f, zero, _CMP_EQ_OQ));
  result = _mm256_blendv_pd(result, x, exact);
  active = _mm256_andnot_pd(exact, active);
  // The bracket: x replaces the end whose sign f has.
  const __m256d sameAsLo = _mm256_xor_pd(_mm256_cmp_pd(f, zero, _CMP_LT_OQ), s.negativeAtLo);  // all ones: differs
  lo = _mm256_blendv_pd(lo, x, _mm256_andnot_pd(sameAsLo, active));
  hi = _mm256_blendv_pd(hi, x, _mm256_and_pd(sameAsLo, active));
  const __m256d closed = _mm256_and_pd(active, _mm256_cmp_pd(_mm256_sub_pd(hi, lo), tol, _CMP_LE_OQ));
  result = _mm256_blendv_pd(result, _mm256_mul_pd(half, _mm256_add_pd(lo, hi)), closed);
  active = _mm256_andnot_pd(closed, active);
  // The next point: Newton, lengthened to minStep, or the midpoint when it leaves the bracket.
  __m256d next = _mm256_sub_pd(x, _mm256_div_pd(f, df));
  const __m256d shortStep = _mm256_cmp_pd(_mm256_andnot_pd(signBit, _mm256_sub_pd(next, x)), minStep, _CMP_LT_OQ);
  // A certified-later lane whose short step stays inside the bracket ends at its end point.
  const __m256d insideNow = _mm256_and_pd(_mm256_cmp_pd(next, lo, _CMP_GT_OQ), _mm256_cmp_pd(next, hi, _CMP_LT_OQ));
  const __m256d settled = _mm256_and_pd(_mm256_and_pd(active, s.certifiedLater), _mm256_and_pd(shortStep, insideNow));
  result = _mm256_blendv_pd(result, next, settled);
  active = _mm256_andnot_pd(settled, active);
  const __m256d signedStep = _mm256_blendv_pd(_mm256_xor_pd(minStep, signBit), minStep, _mm256_cmp_pd(next, x, _CMP_GE_OQ));
  next = _mm256_blendv_pd(next, _mm256_add_pd(x, signedStep), shortStep);
  const __m256d inside = _mm256_and_pd(_mm256_cmp_pd(next, lo, _CMP_GT_OQ), _mm256_cmp_pd(next, hi, _CMP_LT_OQ));
  next = _mm256_blendv_pd(_mm256_mul_pd(half, _mm256_add_pd(lo, hi)), next, inside);
  s.x = _mm256_blendv_pd(x, next, active);
  s.lo = lo;
  s.hi = hi;
  s.active = active;
  s.result = result;
}

// evalValue per lane at x (the same operations).
[[gnu::target("avx2"), gnu::always_inline]] inline __m256d valueLanes(const FourLanes& s, __m256d x) {
  const LanePoint p = lanePoint(x);
  __m256d a[kDegree + 1];
  for (int m = 0; m <= kDegree; ++m)
    a[m] = _mm256_mul_pd(_mm256_blendv_pd(s.c[m], s.c[kDegree - m], p.mirrored), _mm256_set1_pd(binom9[m]));
  return _mm256_mul_pd(_mm256_mul_pd(estrinTenLanes(a, p), p.near8), p.near);
}

// The lanes' results into local[0 .. count - 1]; lanes that ran out of steps: the bracket's
// midpoint. And per lane settle's first certification (by the float coefficients' own values:
// its `certifies`) on the result, the same operations, as byBound[l].
[[gnu::target("avx2"), gnu::always_inline]] inline void endLanes(const FourLanes& s, int count, double* local,
                                                                  bool* byBound) {
  const __m256d result =
      _mm256_blendv_pd(s.result, _mm256_mul_pd(_mm256_set1_pd(0.5), _mm256_add_pd(s.lo, s.hi)), s.active);
  alignas(32) double lane[4];
  _mm256_store_pd(lane, result);
  for (int l = 0; l < count; ++l) local[l] = lane[l];
  const PendingRoot* const* p = s.p;
  const __m256d start = _mm256_setr_pd(p[0]->start, p[1]->start, p[2]->start, p[3]->start);
  const __m256d width = _mm256_setr_pd(p[0]->width, p[1]->width, p[2]->width, p[3]->width);
  // Padding lanes and lanes without a patch decide nothing (their fields may be unset: zeros).
  const auto field = [&](int l, double PendingRoot::*member) { return p[l]->patch ? p[l]->*member : 0.0; };
  const __m256d halfWidth = _mm256_setr_pd(field(0, &PendingRoot::halfWidth), field(1, &PendingRoot::halfWidth),
                                           field(2, &PendingRoot::halfWidth), field(3, &PendingRoot::halfWidth));
  const __m256d margin =
      _mm256_setr_pd(field(0, &PendingRoot::coefficientMargin), field(1, &PendingRoot::coefficientMargin),
                     field(2, &PendingRoot::coefficientMargin), field(3, &PendingRoot::coefficientMargin));
  const __m256d last = _mm256_add_pd(start, width);
  const __m256d at = _mm256_add_pd(start, _mm256_mul_pd(result, width));
  // std::max(at - h, start): start where at - h < start; std::min(at + h, last): last where last < at + h.
  const __m256d down = _mm256_sub_pd(at, halfWidth), up = _mm256_add_pd(at, halfWidth);
  const __m256d before = _mm256_blendv_pd(down, start, _mm256_cmp_pd(down, start, _CMP_LT_OQ));
  const __m256d after = _mm256_blendv_pd(up, last, _mm256_cmp_pd(last, up, _CMP_LT_OQ));
  const __m256d valueBefore = valueLanes(s, _mm256_div_pd(_mm256_sub_pd(before, start), width));
  const __m256d valueAfter = valueLanes(s, _mm256_div_pd(_mm256_sub_pd(after, start), width));
  // startSign: -1 where c[0] < 0, else 1.
  const __m256d startSign = _mm256_blendv_pd(_mm256_set1_pd(1.0), _mm256_set1_pd(-1.0), s.negativeAtLo);
  const __m256d endSign = _mm256_blendv_pd(_mm256_set1_pd(-1.0), _mm256_set1_pd(1.0), s.negativeAtLo);
  const __m256d okBefore = _mm256_or_pd(_mm256_cmp_pd(before, start, _CMP_LE_OQ),
                                        _mm256_cmp_pd(_mm256_mul_pd(startSign, valueBefore), margin, _CMP_GT_OQ));
  const __m256d okAfter = _mm256_or_pd(_mm256_cmp_pd(after, last, _CMP_GE_OQ),
                                       _mm256_cmp_pd(_mm256_mul_pd(endSign, valueAfter), margin, _CMP_GT_OQ));
  const int verdict = _mm256_movemask_pd(_mm256_and_pd(_mm256_and_pd(okBefore, okAfter), s.certifiedLater));
  for (int l = 0; l < count; ++l) byBound[l] = (verdict >> l) & 1;
}

[[gnu::target("avx2")]] inline bool anyActive(const FourLanes& s) { return _mm256_movemask_pd(s.active) != 0; }

[[gnu::target("avx2")]] void refineFourRoots(const PendingRoot* const* in, int count, double* local, uint64_t* steps,
                                             bool* byBound) {
  FourLanes s;
  beginLanes(in, count, s);
  for (int step = 0; step < kMaxRefineSteps && anyActive(s); ++step) stepLanes(s, steps);
  endLanes(s, count, local, byBound);
}

// Five to eight intervals: lanes 0-3 and 4 .. count - 1 as two sets of four, stepped in one loop.
[[gnu::target("avx2")]] void refineEightRoots(const PendingRoot* const* in, int count, double* local, uint64_t* steps,
                                              bool* byBound) {
  FourLanes s[2];
  beginLanes(in, 4, s[0]);
  beginLanes(in + 4, count - 4, s[1]);
  for (int step = 0; step < kMaxRefineSteps; ++step) {
    const bool first = anyActive(s[0]), second = anyActive(s[1]);
    if (!first && !second) break;
    if (first) stepLanes(s[0], steps);
    if (second) stepLanes(s[1], steps + 4);
  }
  endLanes(s[0], 4, local, byBound);
  endLanes(s[1], count - 4, local + 4, byBound + 4);
}
#endif

// --- Roots from the float pass (docs/root_finding.md, "Roots from the float pass") -------------

// The refinement of a float-pass root runs to this fraction of the tolerance (its midpoint then
// lies within an eighth of the tolerance of the float polynomial's root): the float coefficients'
// root may lie up to (bound / slope) from the exact one, and the certification needs the
// estimate within half the tolerance of it. A quarter certified as many roots as a sixteenth on
// ml64 and head-bone at 1024^2, with 3% fewer refinement steps.
constexpr double kFloatRefineFraction = 0x1p-2;
// Ends of the segment this far outside the cell still leave sum_a |B_a(u)| <= (1 + 2^-19)^3 per
// axis, which the point-value bound assumes.
constexpr double kCellSlack = 0x1p-20;
// |computed - exact| of a point value, per unit of max |P - iso| (derivation in the doc: 25
// roundings on each of the 64 paths, 2.8e-15, and the rounding of the point off the segment,
// 2e-14), with room to spare.
constexpr double kPointValueBound = 0x1p-40;

bool endsInsideCell(const SegmentEnds& ends) {
  for (int axis = 0; axis < 3; ++axis)
    for (double u : {ends.u0[axis], ends.u1[axis]})
      if (!(u >= -kCellSlack && u <= 1 + kCellSlack)) return false;
  return true;
}

// The cubic Bernstein weights B_a(u) of one axis.
struct AxisWeights {
  double w[4];
};
AxisWeights bernsteinWeights(double x) {
  const double xc = 1 - x;
  return {{xc * xc * xc, 3 * x * xc * xc, 3 * x * x * xc, x * x * x}};
}

// Local coordinate `axis` of the segment's point at parameter s.
inline double localPoint(const PendingRoot& p, int axis, double s) {
  return p.u0[axis] + s * (p.u1[axis] - p.u0[axis]);
}

// (w0 x0 + w1 x1) + (w2 x2 + w3 x3): the order of every sum of the point values, so that the
// AVX2 code (horizontal adds) gives the same bits.
inline double pairwiseDot(const double (&w)[4], double x0, double x1, double x2, double x3) {
  return (w[0] * x0 + w[1] * x1) + (w[2] * x2 + w[3] * x3);
}

// (patch - iso) at two points of the cell's local coordinates, in double: the Bernstein weights
// per axis, then the contraction over a (x), b (y) and c (z), every sum pairwise.
void patchValuesBaseline(const std::array<float, 64>& bezier, double iso, const AxisWeights (&weights)[2][3],
                         double (&values)[2]) {
  for (int k = 0; k < 2; ++k) {
    const auto& [wx, wy, wz] = weights[k];
    double plane[4];
    for (int c = 0; c < 4; ++c) {
      double line[4];
      for (int b = 0; b < 4; ++b) {
        const float* row = &bezier[std::size_t(4 * (b + 4 * c))];
        line[b] = pairwiseDot(wx.w, row[0] - iso, row[1] - iso, row[2] - iso, row[3] - iso);
      }
      plane[c] = pairwiseDot(wy.w, line[0], line[1], line[2], line[3]);
    }
    values[k] = pairwiseDot(wz.w, plane[0], plane[1], plane[2], plane[3]);
  }
}

#ifdef ISOSPLINE_SEGMENT_AVX2
// The four pairwise sums of rows r0..r3 (4 lanes each), as lanes 0..3.
[[gnu::target("avx2")]] inline __m256d rowSums(__m256d r0, __m256d r1, __m256d r2, __m256d r3) {
  const __m256d h01 = _mm256_hadd_pd(r0, r1), h23 = _mm256_hadd_pd(r2, r3);  // (a0+a1, b0+b1, a2+a3, b2+b3)
  return _mm256_add_pd(_mm256_permute2f128_pd(h01, h23, 0x20), _mm256_permute2f128_pd(h01, h23, 0x31));
}

// bernsteinWeights(x) as one vector, lane a its weight a: the products ((a b) c) of lanes
// a = (xc, 3x, 3x, x), b = (xc, xc, x, x), c = (xc, xc, xc, x), which are bernsteinWeights' own,
// in its order.
[[gnu::target("avx2")]] inline __m256d bernsteinWeightsAvx2(double x) {
  const double xc = 1 - x, x3 = 3 * x;
  return _mm256_mul_pd(_mm256_mul_pd(_mm256_setr_pd(xc, x3, x3, x), _mm256_setr_pd(xc, xc, x, x)),
                       _mm256_setr_pd(xc, xc, xc, x));
}

// patchValuesBaseline with a row of control points per vector and the weights made in registers
// from the points' local coordinates: the same operations on the same values, so the same bits
// (tested).
[[gnu::target("avx2")]] void patchValuesAvx2(const PendingRoot& p, double s0, double s1, double (&values)[2]) {
  const __m256d isoV = _mm256_set1_pd(p.iso);
  __m256d diff[16];  // row b + 4 c, lanes a
  for (int r = 0; r < 16; ++r) diff[r] = _mm256_sub_pd(_mm256_cvtps_pd(_mm_loadu_ps(&(*p.patch)[std::size_t(4 * r)])), isoV);
  for (int k = 0; k < 2; ++k) {
    const double s = k == 0 ? s0 : s1;
    const __m256d wx = bernsteinWeightsAvx2(localPoint(p, 0, s)), wy = bernsteinWeightsAvx2(localPoint(p, 1, s)),
                  wz = bernsteinWeightsAvx2(localPoint(p, 2, s));
    __m256d planes[4];  // per c: the y products of its four lines
    for (int c = 0; c < 4; ++c) {
      const __m256d lines = rowSums(_mm256_mul_pd(wx, diff[4 * c]), _mm256_mul_pd(wx, diff[4 * c + 1]),
                                    _mm256_mul_pd(wx, diff[4 * c + 2]), _mm256_mul_pd(wx, diff[4 * c + 3]));
      planes[c] = _mm256_mul_pd(wy, lines);
    }
    const __m256d z = _mm256_mul_pd(wz, rowSums(planes[0], planes[1], planes[2], planes[3]));
    const __m256d pairs = _mm256_hadd_pd(z, z);  // (z0+z1, z0+z1, z2+z3, z2+z3)
    values[k] = _mm_cvtsd_f64(_mm_add_sd(_mm256_castpd256_pd128(pairs), _mm256_extractf128_pd(pairs, 1)));
  }
}
#endif

// The signs of (patch - iso) at the segment's parameters s0, s1 where the point values clear
// the bound, else 0. Always inline, as blossomsOf and for the same reason (patchValuesAvx2).
[[gnu::always_inline]] inline void certifiedSigns(const PendingRoot& p, double s0, double s1, int (&signs)[2]) {
  double values[2];
#ifdef ISOSPLINE_SEGMENT_AVX2
  if (runsAvx2Paths(floatPassIsa())) {
    // The points and weights are made in registers: stored as scalars and loaded as vectors, they
    // stalled.
    patchValuesAvx2(p, s0, s1, values);
  } else
#endif
  {
    AxisWeights weights[2][3];
    for (int axis = 0; axis < 3; ++axis) {
      weights[0][axis] = bernsteinWeights(localPoint(p, axis, s0));
      weights[1][axis] = bernsteinWeights(localPoint(p, axis, s1));
    }
    patchValuesBaseline(*p.patch, p.iso, weights, values);
  }
  for (int k = 0; k < 2; ++k) signs[k] = values[k] > p.valueBound ? 1 : values[k] < -p.valueBound ? -1 : 0;
}

// The root of a refined pending search, counted in `stats`. A float-pass root (p.patch set) is
// the refined s when (patch - iso) has the start's sign at s - halfWidth and the end's at
// s + halfWidth (or those points lie beyond the interval's ends, whose signs the float pass
// proved): the one root lies between them. The signs come from the float coefficients' own values
// where they clear coefficientMargin, else from the patch's point values in double. Otherwise the
// double pass decides, as without the float pass.
// `byBound`: the vector refinement's verdict of the first certification (endLanes, the same
// operations), or nullptr to compute it here.
double settle(const PendingRoot& p, double local, RootStats& stats, const bool* byBound = nullptr) {
  if (p.patch) {
    const double s = p.start + local * p.width;
    const int startSign = p.coefficients[0] < 0 ? -1 : 1;
    // Points beyond an end of the interval are replaced by the end, whose sign is proven (the
    // segment's ends, or a float subdivision's, whose end coefficients clear the bound): its
    // value is not needed. (The interval's ends are dyadic fractions of the segment: exact.)
    const double first = p.start, last = p.start + p.width;
    const double before = std::max(s - p.halfWidth, first), after = std::min(s + p.halfWidth, last);
    // First the float coefficients' own values at the two points: within the margin of the exact
    // polynomial's (the margin also covers their evaluation's rounding, a de Casteljau bound of
    // 2^-49 max |c|), so a value beyond it has the exact value's sign. They settle most roots
    // (85-87% on ml64 and head-bone) without the patch's two point values.
    const auto certifies = [&] {
      const double beforeLocal = (before - p.start) / p.width, afterLocal = (after - p.start) / p.width;
      return (before <= first || startSign * evalValue(p.coefficients, beforeLocal) > p.coefficientMargin) &&
             (after >= last || -startSign * evalValue(p.coefficients, afterLocal) > p.coefficientMargin);
    };
    if (byBound ? *byBound : certifies()) {
      ++stats.floatRoots;
      ++stats.floatRootsByBound;
      ++stats.roots;
      return p.rootAt(local);
    }
    int signs[2];
    certifiedSigns(p, before, after, signs);
    if ((before > first && signs[0] != startSign) || (after < last && signs[1] != -startSign)) {
      ++stats.floatRootFallbacks;
      // The double pass counts a root it returns at once; its pending interval is settled here.
      RootSearch search;
      doublePass(*p.patch, blossomsOf(p.u0, p.u1), p.directionLength, p.t0, p.t1, p.iso, stats, search);
      if (search.root) return *search.root;
      if (search.pending)
        return settle(*search.pending,
                      refineRoot(search.pending->coefficients, search.pending->tolerance, false, stats), stats);
      // Not reached: the double pass's coefficients have the float ones' proven signs (one
      // change), so it finds the root. Should rounding ever say otherwise, the estimate stands.
    } else {
      ++stats.floatRoots;
    }
  }
  ++stats.roots;
  return p.rootAt(local);
}

// A bound on the distance of float-pass coefficients over C(9, m) (and of their de Casteljau halves)
// from the exact polynomial's: the float pass's E, plus the roundings since, each a few ulp of the
// largest coefficient (the reciprocals of C(9, m): 2^-52 of each; a split: one rounding per level,
// 9 levels, at most kMaxFloatSplitDepth splits; an evaluation: de Casteljau's bound, 2^-49), all
// inside 2^-40 max |c|.
double coefficientMargin(const FloatPassProof& proof, const Coeffs& c) {
  double largest = 0;
  for (double v : c) largest = std::max(largest, std::abs(v));
  return proof.coefficientBound * (1 + 0x1p-20) + 0x1p-40 * largest + 0x1p-1000;
}

// A float-pass root's pending interval [start, start + width] of the segment (its coefficients
// are the caller's, within `margin` of the exact ones): refined to kFloatRefineFraction of the
// tolerance, then certified by those coefficients' values or on the patch.
void pendFloatRoot(const std::array<float, 64>& bezier, double iso, const SegmentEnds& ends, double t0, double t1,
                   double tolT, double dLength, double maxDifference, double margin, double start, double width,
                   PendingRoot& p) {
  const double segmentT = t1 - t0;
  p.tolerance = kFloatRefineFraction * tolT / (width * segmentT);
  p.start = start;
  p.width = width;
  p.t0 = t0;
  p.t1 = t1;
  p.segment = segmentT;
  p.patch = &bezier;
  p.iso = iso;
  for (int axis = 0; axis < 3; ++axis) p.u0[axis] = ends.u0[axis], p.u1[axis] = ends.u1[axis];
  p.directionLength = dLength;
  // Half the tolerance, less a hair for the rounding of s -+ halfWidth.
  p.halfWidth = 0.5 * (1 - 0x1p-30) * tolT / segmentT;
  p.valueBound = kPointValueBound * maxDifference + 0x1p-1000;
  p.coefficientMargin = margin;
}

// Deepest split of the float subdivision; deeper, the double pass decides. Most polygons with
// several sign changes but one root separate in one to three splits.
constexpr int kMaxFloatSplitDepth = 8;

// The float pass's coefficients all clear the bound E but change sign more than once (a bent
// control polygon, or several roots): subdivide them as the double pass does its own (step 6),
// front to back, in double. De Casteljau's halves are convex combinations, so the exact
// polynomial's coefficients on a half stay within E of the computed ones, plus the roundings:
// the reciprocals of C(9, m) (2^-52 of each coefficient) and one per level of each split (9 levels,
// at most kMaxFloatSplitDepth splits: < 2^-45 of max |c|), all inside 2^-40 max |c|. A half whose
// coefficients clear that margin with one sign holds no root; the first with one change holds the
// first root, exactly one (Descartes), which is refined and certified on the patch as a
// float-pass root is (settle: its interval's ends have proven signs). A coefficient within the
// margin, or a depth beyond kMaxFloatSplitDepth: false, `out` unchanged but for the pending
// slot's contents, and the double pass decides. The answer is the double pass's (a root exactly
// when it finds one, within the tolerance of its root; tested), at the float pass's cost.
bool floatSubdivision(const std::array<float, 64>& bezier, double iso, const SegmentEnds& ends, double t0, double t1,
                      double dLength, const FloatPassProof& proof, RootStats& stats, RootSearch& out) {
  const Coeffs& c = out.pending.slot().coefficients;
  // Convex combinations keep the halves' largest coefficient at most the whole's.
  const double margin = coefficientMargin(proof, c);
  const double segmentT = t1 - t0;
  const double tolT = toleranceT(dLength, t0, t1);
  Interval stack[kMaxFloatSplitDepth + 2];
  int top = 0;
  stack[top++] = {c, 0.0, 1.0, 0};
  uint64_t popped = 0, splits = 0;
  while (top > 0) {
    const Interval iv = stack[--top];
    ++popped;
    int changes = 0;
    bool negative = iv.c[0] < 0;
    for (double v : iv.c) {
      if (!(std::abs(v) > margin)) return false;  // a sign in doubt (also NaN)
      if ((v < 0) != negative) ++changes, negative = !negative;
    }
    if (changes == 0) continue;
    if (changes == 1) {
      stats.iterations += popped;
      stats.subdivisions += splits;
      const double widthS = iv.b - iv.a;
      if (!(widthS * segmentT > tolT)) {  // as the double pass: the midpoint is within tolerance
        ++stats.roots;
        ++stats.floatRoots;
        const double s = iv.a + 0.5 * widthS;
        out.root = segmentPoint(t0, t1, segmentT, s);
        return true;
      }
      PendingRoot& p = out.pending.emplace();
      p.coefficients = iv.c;
      pendFloatRoot(bezier, iso, ends, t0, t1, tolT, dLength, proof.maxDifference, margin, iv.a, widthS, p);
      return true;
    }
    if (iv.depth >= kMaxFloatSplitDepth) return false;
    pushHalves(iv, stack, top);
    ++splits;
  }
  // Every half proven free of roots.
  stats.iterations += popped;
  stats.subdivisions += splits;
  ++stats.floatSplitRejects;
  return true;
}

void beginCellSearch(const std::array<float, 64>& bezier, const Vec3& cellOrigin, const Vec3& o,
                              const Vec3& d, double t0, double t1, double iso, RootStats& stats, RootSearch& out) {
  ++stats.calls;
  out.clear();
  if (!(t0 <= t1)) return;  // also NaN
  const SegmentEnds ends = segmentEnds(cellOrigin, o, d, t0, t1);
  const SegmentBlossoms blossoms = blossomsOf(ends.u0, ends.u1);
  // The float pass proves the double pass's early out (all ten coefficients of one strict sign)
  // for most rays that miss the surface, and isolates the one root of most that hit it.
  // A float-pass root's coefficients go straight into the pending interval (engaged below only if
  // the proof gives one).
  PendingRoot& p = out.pending.slot();
  const FloatPassProof proof = float_reject_kernel::proveFloatPass(bezier, blossoms, iso, p.coefficients);
  if (proof.kind == FloatPassProof::Kind::NoRoot) {
    ++stats.earlyOuts;
    ++stats.floatRejects;
    return;
  }
  const double dLength = length(d);
  if (proof.kind == FloatPassProof::Kind::OneRoot && endsInsideCell(ends)) {
    const double segmentT = t1 - t0;
    const double tolT = toleranceT(dLength, t0, t1);
    if (!(segmentT > tolT)) {  // as the double pass: any point of the segment is within tolerance
      ++stats.roots;
      ++stats.floatRoots;
      out.root = t0 + 0.5 * segmentT;
      return;
    }
    out.pending.emplace();  // p, its coefficients already filled
    pendFloatRoot(bezier, iso, ends, t0, t1, tolT, dLength, proof.maxDifference,
                  coefficientMargin(proof, p.coefficients), 0, 1, p);
    return;
  }
  if (proof.kind == FloatPassProof::Kind::SeveralChanges && endsInsideCell(ends) &&
      floatSubdivision(bezier, iso, ends, t0, t1, dLength, proof, stats, out))
    return;
  doublePass(bezier, blossoms, dLength, t0, t1, iso, stats, out);
}

void refinePending(const PendingRoot* const* pending, std::size_t count, double* roots, RootStats& stats) {
  std::size_t done = 0;
#ifdef ISOSPLINE_SEGMENT_AVX2
  if (runsAvx2Paths(floatPassIsa()) && count > 1) {
    for (std::size_t lanes; done < count; done += lanes) {
      lanes = std::min<std::size_t>(8, count - done);
      double local[8];
      uint64_t steps[8] = {};
      bool byBound[8];
      if (lanes > 4)
        refineEightRoots(pending + done, int(lanes), local, steps, byBound);
      else
        refineFourRoots(pending + done, int(lanes), local, steps, byBound);
      for (std::size_t l = 0; l < lanes; ++l) {
        stats.refineSteps += steps[l];
        stats.iterations += steps[l];
        roots[done + l] = settle(*pending[done + l], local[l], stats, &byBound[l]);
      }
    }
    return;
  }
#endif
  for (; done < count; ++done) {
    const PendingRoot& p = *pending[done];
    roots[done] = settle(p, refineRoot(p.coefficients, p.tolerance, p.patch != nullptr, stats), stats);
  }
}

std::optional<double> finishCellSearch(const RootSearch& search, RootStats& stats) {
  if (!search.pending) return search.root;
  double root;
  const PendingRoot* one = &*search.pending;
  refinePending(&one, 1, &root, stats);
  return root;
}

}  // namespace
}  // namespace isospline::root_find_kernel

#pragma GCC diagnostic pop
