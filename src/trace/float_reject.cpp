// The float first pass of the per-cell root finder (docs/root_finding.md, "Float first pass").
//
// The same contraction as the double pass, in float and in another order: z first (rows of 16
// contiguous control points), then y, the merge of the y and z indices (k + l), then x, each
// stage a plain loop over contiguous lanes that the compiler vectorises. The kernel is compiled
// twice, for the x86-64 baseline (SSE2) and with target("avx2"), and the CPU picks one at
// start-up. Binomial weights C(3, j) are folded into the float matrices and the final 1 / C(9, m)
// is never applied (it does not change a sign), so each path from a control point to a
// coefficient sees at most kFloatRoundings roundings whatever order the sums take.
#include "isospline/trace/float_reject.h"

#include <cmath>
#include <cstdlib>
#include <cstring>

#if (defined(__x86_64__) || defined(__i386__)) && (defined(__GNUC__) || defined(__clang__))
#define ISOSPLINE_HAVE_AVX2_CLONE 1
#endif

namespace isospline {
namespace {

constexpr double binom3[4] = {1, 3, 3, 1};
constexpr double binom9[10] = {1, 9, 36, 84, 126, 126, 84, 36, 9, 1};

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
// when every blossom column sum is <= 2; a flushed weight costs less than 2^-119 |P - iso|.
// Both are covered by 2^-100 (1 + max |P - iso|).
constexpr double kAbsoluteSlack = 0x1p-100;
// Input the bound is derived for: blossom column sums (sum_a |M[a][j]|, 1 inside the cell,
// 1 + a few ulp on a clipped segment) up to this; |P - iso| and |iso| far below float overflow.
constexpr double kMaxColumnSum = 2;
constexpr double kMaxMagnitude = 0x1p100;

// The float weights: C(3, j) M[axis][a][j] rounded to float, [axis][a][j].
struct FloatWeights {
  float w[3][4][4];
};

// Larger of the two; a NaN x is dropped (a NaN control point makes every coefficient NaN, and
// NaN coefficients fail the sign test anyway). Compiles to maxps, unlike std::fmax.
inline float larger(float m, float x) { return x > m ? x : m; }

// The kernel: C(9, m) times the degree-9 coefficients, and max |P - iso| over the control net
// (both in float). Inlined into the two ISA wrappers below, so each gets its own code.
[[gnu::always_inline]] inline void scaledCoefficients(const float* bezier, float isoF,
                                                      const FloatWeights& fw, float out[10],
                                                      float& maxAbs) {
  const auto& wx = fw.w[0];
  const auto& wy = fw.w[1];
  const auto& wz = fw.w[2];
  float p[64];
  for (int i = 0; i < 64; ++i) p[i] = bezier[i] - isoF;
  float laneMax[16] = {};
  for (int c = 0; c < 4; ++c)
    for (int i = 0; i < 16; ++i) laneMax[i] = larger(laneMax[i], std::fabs(p[16 * c + i]));
  maxAbs = 0;
  for (float v : laneMax) maxAbs = larger(maxAbs, v);

  // z: t[l][b][a] = sum_c wz[c][l] p[c][b][a], 16 contiguous lanes per (l, c).
  float t[64] = {};
  for (int l = 0; l < 4; ++l)
    for (int c = 0; c < 4; ++c)
      for (int ba = 0; ba < 16; ++ba) t[16 * l + ba] += wz[c][l] * p[16 * c + ba];
  // y: u[k][l][a] = sum_b wy[b][k] t[l][b][a], 16 lanes (l, a) per (k, b).
  float u[64] = {};
  for (int k = 0; k < 4; ++k)
    for (int b = 0; b < 4; ++b)
      for (int l = 0; l < 4; ++l)
        for (int a = 0; a < 4; ++a) u[16 * k + 4 * l + a] += wy[b][k] * t[16 * l + 4 * b + a];
  // Merge n = k + l: v[n][a].
  float v[7 * 4] = {};
  for (int k = 0; k < 4; ++k)
    for (int l = 0; l < 4; ++l)
      for (int a = 0; a < 4; ++a) v[4 * (k + l) + a] += u[16 * k + 4 * l + a];
  // x: w[n][j] = sum_a v[n][a] wx[a][j], 4 lanes j per (n, a).
  float w[7 * 4] = {};
  for (int n = 0; n < 7; ++n)
    for (int a = 0; a < 4; ++a)
      for (int j = 0; j < 4; ++j) w[4 * n + j] += v[4 * n + a] * wx[a][j];
  // Anti-diagonals m = n + j.
  for (int m = 0; m < 10; ++m) out[m] = 0;
  for (int n = 0; n < 7; ++n)
    for (int j = 0; j < 4; ++j) out[n + j] += w[4 * n + j];
}

void scaledCoefficientsBaseline(const float* bezier, float isoF, const FloatWeights& fw,
                                float out[10], float& maxAbs) {
  scaledCoefficients(bezier, isoF, fw, out, maxAbs);
}

#ifdef ISOSPLINE_HAVE_AVX2_CLONE
[[gnu::target("avx2")]] void scaledCoefficientsAvx2(const float* bezier, float isoF,
                                                    const FloatWeights& fw, float out[10],
                                                    float& maxAbs) {
  scaledCoefficients(bezier, isoF, fw, out, maxAbs);
}

bool cpuHasAvx2() {
  __builtin_cpu_init();  // needed when called before constructors run, as here
  return __builtin_cpu_supports("avx2");
}
#else
bool cpuHasAvx2() { return false; }
#endif

SimdIsa chooseIsa() {
  const char* forced = std::getenv("ISOSPLINE_ROOT_ISA");
  if (forced && std::strcmp(forced, "baseline") == 0) return SimdIsa::Baseline;
  return cpuHasAvx2() ? SimdIsa::Avx2 : SimdIsa::Baseline;
}

SimdIsa gIsa = chooseIsa();

// Float pass and its bound; scaledBound[m] bounds |float coefficient - C(9, m) r_m| for the
// double pass's r_m.
detail::FloatPassResult runFloatPass(const std::array<float, 64>& bezier,
                                     const SegmentBlossoms& blossoms, double iso) {
  detail::FloatPassResult result;
  // Column sums S_axis = max_j sum_a |M[a][j]|; their product bounds sum |weight| of every
  // normalised coefficient (the weights C(3,j) C(3,k) C(3,l) / C(9,m) over j + k + l = m sum to 1).
  FloatWeights fw;
  double columnSumProduct = 1;
  for (int axis = 0; axis < 3; ++axis) {
    double columnMax = 0;
    for (int j = 0; j < 4; ++j) {
      double sum = 0;
      for (int a = 0; a < 4; ++a) {
        const double m = blossoms.m[axis][a][j];
        sum += std::fabs(m);
        fw.w[axis][a][j] = static_cast<float>(binom3[j] * m);
      }
      if (!(sum <= kMaxColumnSum)) return result;  // also NaN
      if (sum > columnMax) columnMax = sum;
    }
    columnSumProduct *= columnMax;
  }
  if (!(std::fabs(iso) <= kMaxMagnitude)) return result;
  const float isoF = static_cast<float>(iso);
  const double isoError = std::fabs(iso - static_cast<double>(isoF));  // exact (Sterbenz)

  float maxAbs = 0;
#ifdef ISOSPLINE_HAVE_AVX2_CLONE
  if (gIsa == SimdIsa::Avx2)
    scaledCoefficientsAvx2(bezier.data(), isoF, fw, result.scaledCoeffs.data(), maxAbs);
  else
#endif
    scaledCoefficientsBaseline(bezier.data(), isoF, fw, result.scaledCoeffs.data(), maxAbs);
  // max |P - isoF| over the exact differences: the float one is rounded by at most 2^-24.
  const double maxDiff = static_cast<double>(maxAbs) * (1 + 0x1p-22);
  if (!(maxDiff <= kMaxMagnitude)) return result;  // also NaN and infinite control points
  const double sumWeights = columnSumProduct * (1 + 0x1p-40);
  // |float - double| <= S (kappa max |P - iso| + |iso - isoF|) + slack, with
  // max |P - iso| <= max |P - isoF| + |iso - isoF|; iso's float rounding shifts every control
  // point alike, so it enters once per unit of sum |weight|.
  const double bound =
      (sumWeights * (kRelativeBound * (maxDiff + isoError) + isoError) +
       kAbsoluteSlack * (1 + maxDiff)) *
      (1 + 0x1p-40);
  for (int m = 0; m < 10; ++m) result.scaledBound[m] = binom9[m] * bound * (1 + 0x1p-40);
  result.boundValid = true;
  return result;
}

}  // namespace

const char* simdIsaName(SimdIsa isa) { return isa == SimdIsa::Avx2 ? "avx2" : "baseline"; }

SimdIsa floatPassIsa() { return gIsa; }

bool floatPassProvesNoRoot(const std::array<float, 64>& bezier, const SegmentBlossoms& blossoms,
                           double iso) {
  const detail::FloatPassResult pass = runFloatPass(bezier, blossoms, iso);
  if (!pass.boundValid) return false;
  // NaN coefficients fail both comparisons.
  bool allAbove = true, allBelow = true;
  for (int m = 0; m < 10; ++m) {
    const double c = pass.scaledCoeffs[m], e = pass.scaledBound[m];
    allAbove = allAbove && c > e;
    allBelow = allBelow && c < -e;
  }
  return allAbove || allBelow;
}

namespace detail {

bool setFloatPassIsa(SimdIsa isa) {
  if (isa == SimdIsa::Avx2 && !cpuHasAvx2()) return false;
  gIsa = isa;
  return true;
}

FloatPassResult floatPass(const std::array<float, 64>& bezier, const SegmentBlossoms& blossoms,
                          double iso) {
  return runFloatPass(bezier, blossoms, iso);
}

}  // namespace detail
}  // namespace isospline
