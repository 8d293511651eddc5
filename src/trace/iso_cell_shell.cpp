#include "isospline/trace/iso_cell_shell.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "isospline/core/cpu_features.h"
#include "isospline/core/lane_vectors.h"
#include "isospline/trace/float_reject.h"
#include "isospline/trace/root_find.h"

#if (defined(__x86_64__) || defined(__i386__)) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>
#define ISOSPLINE_SHELL_AVX2 1
#endif

namespace isospline {

namespace {
// A box axis narrower than this (cell widths) gets no terms in that axis: the fit's coefficients
// there would be divided by the width.
constexpr double kMinWidth = 1e-3;

// The 10 quadratic monomials, in box coordinates u: 1, u_0, u_1, u_2, u_0^2, u_1^2, u_2^2,
// u_0 u_1, u_0 u_2, u_1 u_2; each as its exponents per axis.
constexpr int kTerms = 10;
constexpr int kExponents[kTerms][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {2, 0, 0},
                                       {0, 2, 0}, {0, 0, 2}, {1, 1, 0}, {1, 0, 1}, {0, 1, 1}};

// The degree-3 Bernstein coefficient a of u^e (degree elevation: C(a, e) / C(3, e)).
constexpr double elevated(int e, int a) { return e == 0 ? 1.0 : e == 1 ? a / 3.0 : a * (a - 1) / 6.0; }

// Per axis, the degree-3 Bernstein coefficients of u and u^2 at a = 0..3 (of 1: all 1).
constexpr double kLinear[4] = {elevated(1, 0), elevated(1, 1), elevated(1, 2), elevated(1, 3)};
constexpr double kSquare[4] = {elevated(2, 0), elevated(2, 1), elevated(2, 2), elevated(2, 3)};

// The inverse of the normal equations' matrix G = A^T A, A[n][t] the tricubic Bernstein
// coefficient n = a + 4 (b + 4 c) of monomial t (positive definite: the monomials are independent
// on the 4^3 grid), by Gauss-Jordan with partial pivoting, once.
using Matrix = std::array<std::array<double, 10>, 10>;
Matrix inverseGram() {
  double m[kTerms][2 * kTerms] = {};
  for (int i = 0; i < kTerms; ++i) {
    for (int j = 0; j < kTerms; ++j)
      for (int n = 0; n < 64; ++n) {
        const int a[3] = {n % 4, n / 4 % 4, n / 16};
        double product = 1;
        for (int axis = 0; axis < 3; ++axis)
          product *= elevated(kExponents[i][axis], a[axis]) * elevated(kExponents[j][axis], a[axis]);
        m[i][j] += product;
      }
    m[i][kTerms + i] = 1;
  }
  for (int col = 0; col < kTerms; ++col) {
    int pivot = col;
    for (int i = col + 1; i < kTerms; ++i)
      if (std::abs(m[i][col]) > std::abs(m[pivot][col])) pivot = i;
    std::swap(m[col], m[pivot]);
    const double inverse = 1 / m[col][col];
    for (double& v : m[col]) v *= inverse;
    for (int i = 0; i < kTerms; ++i) {
      if (i == col) continue;
      const double f = m[i][col];
      for (int j = 0; j < 2 * kTerms; ++j) m[i][j] -= f * m[col][j];
    }
  }
  Matrix g{};
  for (int i = 0; i < kTerms; ++i)
    for (int j = 0; j < kTerms; ++j) g[std::size_t(i)][std::size_t(j)] = m[i][kTerms + j];
  return g;
}

const Matrix& gramInverse() {
  static const Matrix g = inverseGram();
  return g;
}

// A^T q, the fit's right-hand side, from the net's sums over one axis (each moment is a product of
// per-axis weights, so it needs the 4x4 sums of the net over the third index only).
std::array<double, 10> moments(const double q[64]) {
  double xy[4][4] = {}, xz[4][4] = {}, yz[4][4] = {};  // sums over z, y, x
  for (int c = 0; c < 4; ++c)
    for (int b = 0; b < 4; ++b)
      for (int a = 0; a < 4; ++a) {
        const double v = q[a + 4 * (b + 4 * c)];
        xy[a][b] += v, xz[a][c] += v, yz[b][c] += v;
      }
  std::array<double, 10> m{};
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) {
      m[0] += xy[i][j];
      m[1] += kLinear[i] * xy[i][j], m[2] += kLinear[j] * xy[i][j];
      m[4] += kSquare[i] * xy[i][j], m[5] += kSquare[j] * xy[i][j];
      m[3] += kLinear[j] * xz[i][j], m[6] += kSquare[j] * xz[i][j];
      m[7] += kLinear[i] * kLinear[j] * xy[i][j];
      m[8] += kLinear[i] * kLinear[j] * xz[i][j];
      m[9] += kLinear[i] * kLinear[j] * yz[i][j];
    }
  return m;
}

// A quadratic in the coefficient order of kExponents (the cross terms 01, 02, 12).
using Quadratic = std::array<double, kTerms>;
constexpr int kCrossTerm[3][3] = {{-1, 7, 8}, {7, -1, 9}, {8, 9, -1}};

// The quadratic of u = alpha x + beta (per axis) as a quadratic of x.
Quadratic substitute(const Quadratic& k, const double alpha[3], const double beta[3]) {
  Quadratic h{};
  h[0] = k[0];
  for (int i = 0; i < 3; ++i) {
    h[0] += k[1 + i] * beta[i] + k[4 + i] * beta[i] * beta[i];
    h[1 + i] = k[1 + i] * alpha[i] + 2 * k[4 + i] * alpha[i] * beta[i];
    h[4 + i] = k[4 + i] * alpha[i] * alpha[i];
  }
  for (int i = 0; i < 3; ++i)
    for (int j = i + 1; j < 3; ++j) {
      const double c = k[kCrossTerm[i][j]];
      h[0] += c * beta[i] * beta[j];
      h[1 + i] += c * alpha[i] * beta[j];
      h[1 + j] += c * alpha[j] * beta[i];
      h[kCrossTerm[i][j]] = c * alpha[i] * alpha[j];
    }
  return h;
}

}  // namespace

CellShell isoCellShell(const std::array<float, 64>& bezier, double iso, const LocalBox& clipped,
                       const ClipNet* lastNet) {
  // The last round's net when there is one (its box holds the clipped one): no contraction here.
  const bool reuse = lastNet && lastNet->valid;
  const LocalBox& box = reuse ? lastNet->box : clipped;
  // max |P| in float (exact), NaN and infinities caught after the loop (which then vectorises).
  float largestPoint = 0;
  bool finite = true;
  for (float v : bezier) {
    finite &= std::abs(v) <= std::numeric_limits<float>::max();
    largestPoint = std::max(largestPoint, std::abs(v));
  }
  if (!finite) return CellShell{};
  const double scale = std::max(std::abs(iso), double(largestPoint));
  double ownNet[64];
  if (!reuse) subBoxControlNet(bezier, iso, box.lo, box.hi, ownNet);
  const double* q = reuse ? lastNet->q.data() : ownNet;
  // Least squares: k = G^-1 A^T q.
  const Matrix& g = gramInverse();
  const std::array<double, 10> m = moments(q);
  Quadratic k{};
  for (int t = 0; t < kTerms; ++t)
    for (int u = 0; u < kTerms; ++u) k[std::size_t(t)] += g[std::size_t(t)][std::size_t(u)] * m[std::size_t(u)];
  // u = (x - lo) / width per axis; a flat axis keeps no terms.
  double alpha[3], beta[3], width[3];
  for (int i = 0; i < 3; ++i) {
    width[i] = box.hi[i] - box.lo[i];
    const bool flat = !(width[i] >= kMinWidth);
    alpha[i] = flat ? 0 : 1 / width[i];
    beta[i] = flat ? 0 : -box.lo[i] / width[i];
    if (flat)
      for (int t = 1; t < kTerms; ++t)
        if (kExponents[t][i] > 0) k[std::size_t(t)] = 0;
  }
  const Quadratic h = substitute(k, alpha, beta);
  // Integers in units of max |h_t| / 32767 (rounded to float, so int16 * unit is exact in double).
  double largest = 0;
  for (double v : h) largest = std::max(largest, std::abs(v));
  const float unit = float(largest / 32767);
  if (!(unit >= 0x1p-100f && unit <= 0x1p100f)) return CellShell{};  // also NaN; zero: Q = 0 proves nothing
  CellShell shell;
  shell.unit = unit;
  // Any integers would do (the residual below is that of the stored ones): the reciprocal, and
  // rounding half away from zero by truncation, instead of 10 divisions and nearbyint or lrint
  // (library calls without SSE4.1).
  Quadratic stored{};
  const double perUnit = 1 / double(unit);
  for (int t = 0; t < kTerms; ++t) {
    const double scaled = std::clamp(h[std::size_t(t)] * perUnit, -32767.0, 32767.0);
    const double units = double(int(scaled + (scaled < 0 ? -0.5 : 0.5)));
    shell.coefficients[std::size_t(t)] = int16_t(units);
    stored[std::size_t(t)] = units * double(unit);
  }
  // The stored quadratic back on the box, x = lo + width u, and the extremes of its signed
  // residual q - Q against the net at every control point.
  const double lo[3] = {box.lo.x, box.lo.y, box.lo.z};
  auto residualRange = [&](const Quadratic& quadratic, double& above, double& below) {
    const Quadratic onBox = substitute(quadratic, width, lo);
    // Its Bernstein coefficients on the box are sums of per-pair tables,
    //   Q_abc = [k_0 + X(a) + Y(b) + k_7 a b / 9] + [Z(c) + k_9 b c / 9] + [k_8 a c / 9],
    // with X(a) = k_1 a / 3 + k_4 a (a - 1) / 6 and so on.
    double tableXY[4][4], tableYZ[4][4], tableXZ[4][4];
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) {
        const double li = kLinear[i], lj = kLinear[j];
        tableXY[i][j] = onBox[0] + (onBox[1] * li + onBox[4] * kSquare[i]) +
                        (onBox[2] * lj + onBox[5] * kSquare[j]) + onBox[7] * li * lj;
        tableYZ[i][j] = (onBox[3] * lj + onBox[6] * kSquare[j]) + onBox[9] * li * lj;
        tableXZ[i][j] = onBox[8] * li * lj;
      }
    above = below = 0;
    for (int c = 0; c < 4; ++c)
      for (int b = 0; b < 4; ++b)
        for (int a = 0; a < 4; ++a) {
          const double e = q[a + 4 * (b + 4 * c)] - (tableXY[a][b] + tableYZ[b][c] + tableXZ[a][c]);
          above = std::max(above, e);
          below = std::min(below, e);
        }
  };
  double above, below;
  residualRange(stored, above, below);
  // Least squares balances the residuals' squares, not their extremes: moving Q's constant term
  // to the middle of [below, above] (in whole units) narrows max |q - Q| for free, and the shell
  // with it. The residual is then measured again on the stored integers. (std::trunc, not a cast
  // to int: the residuals may be many units more than int holds where the fit is nearly zero.)
  const double shiftUnits = std::trunc((above + below) * 0.5 * perUnit);
  const double shiftedConstant = double(shell.coefficients[0]) + shiftUnits;
  if (shiftUnits != 0 && std::abs(shiftedConstant) <= 32767) {
    shell.coefficients[0] = int16_t(shiftedConstant);
    stored[0] = shiftedConstant * double(unit);
    residualRange(stored, above, below);
  }
  const double residual = std::max(above, -below);
  // |grad Q|_1 over the cell (|x_i| <= 1).
  double gradientBound = 0;
  for (int i = 0; i < 3; ++i)
    gradientBound += std::abs(stored[std::size_t(1 + i)]) + 2 * std::abs(stored[std::size_t(4 + i)]) +
                     2 * std::abs(stored[std::size_t(7 + i)]);
  const double halfWidth = (residual + kCellBoundRelativeMargin * scale) * (1 + 1e-6) + kShellPositionMargin * gradientBound;
  // In units, rounded up, plus one unit for the rounding of evaluating P (|c_t| <= 32767, |x| <= 2:
  // far below one unit).
  const double halfWidthUnits = std::ceil(halfWidth / unit) + 1;
  if (!(halfWidthUnits < CellShell::kUnknown)) return CellShell{};  // also NaN
  shell.halfWidthUnits = uint16_t(halfWidthUnits);
  return shell;
}

namespace {
#ifdef ISOSPLINE_SHELL_AVX2
// (Functions, not lambdas: a lambda in a target("avx2") function does not inherit the target.)
[[gnu::target("avx2")]] inline __m256d add(__m256d a, __m256d b) { return _mm256_add_pd(a, b); }
[[gnu::target("avx2")]] inline __m256d mul(__m256d a, __m256d b) { return _mm256_mul_pd(a, b); }
[[gnu::target("avx2")]] inline __m256d greater(__m256d a, __m256d b) { return _mm256_cmp_pd(a, b, _CMP_GT_OQ); }
[[gnu::target("avx2")]] inline __m256d less(__m256d a, __m256d b) { return _mm256_cmp_pd(a, b, _CMP_LT_OQ); }
[[gnu::target("avx2")]] inline __m256d both(__m256d a, __m256d b) { return _mm256_and_pd(a, b); }
// The shell's P at the lanes' points: c0 + x (c1 + c4 x + c7 y + c8 z) + y (c2 + c5 y + c9 z) +
// z (c3 + c6 z), left to right as segmentMissesShell's.
[[gnu::target("avx2")]] inline __m256d shellValue(const __m256d (&c)[10], __m256d x, __m256d y, __m256d z) {
  const __m256d a = mul(x, add(add(add(c[1], mul(c[4], x)), mul(c[7], y)), mul(c[8], z)));
  const __m256d b = mul(y, add(add(c[2], mul(c[5], y)), mul(c[9], z)));
  const __m256d e = mul(z, add(c[3], mul(c[6], z)));
  return add(add(add(c[0], a), b), e);
}

// segmentMissesShell with lane l of every vector the segment l: each expression written in the
// scalar code's order, each `&`, `|` and select a mask operation, so each lane decides alike.
[[gnu::target("avx2")]] unsigned segmentsMissShellAvx2(const CellShell& shell, const Vec3* localOrigin, const Vec3* d,
                                                       const double* t0, const double* t1, int count) {
  // Lanes beyond count repeat the last segment (and are masked off). Gathered straight into
  // registers: a vector load of four scalar stores would wait for them to retire.
  const int i1 = std::min(1, count - 1), i2 = std::min(2, count - 1), i3 = std::min(3, count - 1);
  const Vec3 *o0 = &localOrigin[0], *o1 = &localOrigin[i1], *o2 = &localOrigin[i2], *o3 = &localOrigin[i3];
  const Vec3 *d0 = &d[0], *d1 = &d[i1], *d2 = &d[i2], *d3 = &d[i3];
  const __m256d ox = _mm256_setr_pd(o0->x, o1->x, o2->x, o3->x), oy = _mm256_setr_pd(o0->y, o1->y, o2->y, o3->y),
                oz = _mm256_setr_pd(o0->z, o1->z, o2->z, o3->z);
  const __m256d dx = _mm256_setr_pd(d0->x, d1->x, d2->x, d3->x), dy = _mm256_setr_pd(d0->y, d1->y, d2->y, d3->y),
                dz = _mm256_setr_pd(d0->z, d1->z, d2->z, d3->z);
  const __m256d s0 = _mm256_setr_pd(t0[0], t0[i1], t0[i2], t0[i3]), s1 = _mm256_setr_pd(t1[0], t1[i1], t1[i2], t1[i3]);
  __m256d c[10];
  for (int i = 0; i < 10; ++i) c[i] = _mm256_set1_pd(double(shell.coefficients[std::size_t(i)]));
  // p0 = localOrigin + d t0, p1 = localOrigin + d t1.
  const __m256d p0x = add(ox, mul(dx, s0)), p0y = add(oy, mul(dy, s0)), p0z = add(oz, mul(dz, s0));
  const __m256d p1x = add(ox, mul(dx, s1)), p1y = add(oy, mul(dy, s1)), p1z = add(oz, mul(dz, s1));
  const __m256d q0 = shellValue(c, p0x, p0y, p0z), q1 = shellValue(c, p1x, p1y, p1z);
  const __m256d h = _mm256_set1_pd(double(shell.halfWidthUnits)), minusH = _mm256_set1_pd(-double(shell.halfWidthUnits));
  const __m256d above = both(greater(q0, h), greater(q1, h)), below = both(less(q0, minusH), less(q1, minusH));
  const __m256d two = _mm256_set1_pd(2.0), four = _mm256_set1_pd(4.0), zero = _mm256_setzero_pd();
  // gradient = (c1 + 2 c4 x + c7 y + c8 z, c2 + 2 c5 y + c7 x + c9 z, c3 + 2 c6 z + c8 x + c9 y) at p0.
  const __m256d gx = add(add(add(c[1], mul(mul(two, c[4]), p0x)), mul(c[7], p0y)), mul(c[8], p0z));
  const __m256d gy = add(add(add(c[2], mul(mul(two, c[5]), p0y)), mul(c[7], p0x)), mul(c[9], p0z));
  const __m256d gz = add(add(add(c[3], mul(mul(two, c[6]), p0z)), mul(c[8], p0x)), mul(c[9], p0y));
  const __m256d slope = add(add(mul(gx, dx), mul(gy, dy)), mul(gz, dz));  // dot(gradient, d)
  const __m256d curvature = add(add(add(add(add(mul(mul(c[4], dx), dx), mul(mul(c[5], dy), dy)), mul(mul(c[6], dz), dz)),
                                            mul(mul(c[7], dx), dy)),
                                        mul(mul(c[8], dx), dz)),
                                    mul(mul(c[9], dy), dz));
  const __m256d length = _mm256_sub_pd(s1, s0);
  // -slope as 0 - slope: only the sign of a zero differs, which no comparison below sees.
  const __m256d turnsAbove = both(both(above, greater(curvature, zero)),
                                  both(less(slope, zero), less(_mm256_sub_pd(zero, slope), mul(mul(two, curvature), length))));
  const __m256d turnsBelow = both(both(below, less(curvature, zero)),
                                  both(greater(slope, zero), less(slope, mul(mul(_mm256_set1_pd(-2.0), curvature), length))));
  const __m256d turnsBack = _mm256_or_pd(turnsAbove, turnsBelow);
  const __m256d offset = _mm256_blendv_pd(add(q0, h), _mm256_sub_pd(q0, h), above);
  const __m256d vertexBeyond = greater(mul(mul(four, curvature), offset), mul(slope, slope));
  const __m256d all = _mm256_castsi256_pd(_mm256_set1_epi64x(-1));
  const __m256d misses = both(_mm256_or_pd(above, below), _mm256_or_pd(_mm256_andnot_pd(turnsBack, all), vertexBeyond));
  return unsigned(_mm256_movemask_pd(misses)) & ((1u << count) - 1);
}

ISOSPLINE_AVX512_BEGIN
[[ISOSPLINE_AVX512_TARGET]] inline __m512d add(__m512d a, __m512d b) { return _mm512_add_pd(a, b); }
[[ISOSPLINE_AVX512_TARGET]] inline __m512d mul(__m512d a, __m512d b) { return _mm512_mul_pd(a, b); }
[[ISOSPLINE_AVX512_TARGET]] inline __mmask8 greater(__m512d a, __m512d b) { return _mm512_cmp_pd_mask(a, b, _CMP_GT_OQ); }
[[ISOSPLINE_AVX512_TARGET]] inline __mmask8 less(__m512d a, __m512d b) { return _mm512_cmp_pd_mask(a, b, _CMP_LT_OQ); }
[[ISOSPLINE_AVX512_TARGET]] inline __m512d shellValue(const __m512d (&c)[10], __m512d x, __m512d y, __m512d z) {
  const __m512d a = mul(x, add(add(add(c[1], mul(c[4], x)), mul(c[7], y)), mul(c[8], z)));
  const __m512d b = mul(y, add(add(c[2], mul(c[5], y)), mul(c[9], z)));
  const __m512d e = mul(z, add(c[3], mul(c[6], z)));
  return add(add(add(c[0], a), b), e);
}

// segmentsMissShellAvx2's operations on eight lanes of a 16-ray packet (`rays` at the first of
// them, components 16 apart; t0, t1 likewise), masks for its vector masks; lanes outside `lanes`
// load zeros and are dropped.
[[ISOSPLINE_AVX512_TARGET]] unsigned segmentsMissShellEightAvx512(const CellShell& shell, const double* rays,
                                                                        const Vec3& cellOrigin, const double* t0,
                                                                        const double* t1, unsigned lanes) {
  const __mmask8 active = __mmask8(lanes);
  // The local origin o - cellOrigin, as the callback forms it.
  const __m512d ox = _mm512_sub_pd(_mm512_maskz_loadu_pd(active, rays), _mm512_set1_pd(cellOrigin.x));
  const __m512d oy = _mm512_sub_pd(_mm512_maskz_loadu_pd(active, rays + 16), _mm512_set1_pd(cellOrigin.y));
  const __m512d oz = _mm512_sub_pd(_mm512_maskz_loadu_pd(active, rays + 32), _mm512_set1_pd(cellOrigin.z));
  const __m512d dx = _mm512_maskz_loadu_pd(active, rays + 48), dy = _mm512_maskz_loadu_pd(active, rays + 64),
                dz = _mm512_maskz_loadu_pd(active, rays + 80);
  const __m512d s0 = _mm512_maskz_loadu_pd(active, t0), s1 = _mm512_maskz_loadu_pd(active, t1);
  __m512d c[10];
  for (int i = 0; i < 10; ++i) c[i] = _mm512_set1_pd(double(shell.coefficients[std::size_t(i)]));
  const __m512d p0x = add(ox, mul(dx, s0)), p0y = add(oy, mul(dy, s0)), p0z = add(oz, mul(dz, s0));
  const __m512d p1x = add(ox, mul(dx, s1)), p1y = add(oy, mul(dy, s1)), p1z = add(oz, mul(dz, s1));
  const __m512d q0 = shellValue(c, p0x, p0y, p0z), q1 = shellValue(c, p1x, p1y, p1z);
  const __m512d h = _mm512_set1_pd(double(shell.halfWidthUnits)), minusH = _mm512_set1_pd(-double(shell.halfWidthUnits));
  const __mmask8 above = greater(q0, h) & greater(q1, h), below = less(q0, minusH) & less(q1, minusH);
  const __m512d two = _mm512_set1_pd(2.0), four = _mm512_set1_pd(4.0), zero = _mm512_setzero_pd();
  const __m512d gx = add(add(add(c[1], mul(mul(two, c[4]), p0x)), mul(c[7], p0y)), mul(c[8], p0z));
  const __m512d gy = add(add(add(c[2], mul(mul(two, c[5]), p0y)), mul(c[7], p0x)), mul(c[9], p0z));
  const __m512d gz = add(add(add(c[3], mul(mul(two, c[6]), p0z)), mul(c[8], p0x)), mul(c[9], p0y));
  const __m512d slope = add(add(mul(gx, dx), mul(gy, dy)), mul(gz, dz));
  const __m512d curvature = add(add(add(add(add(mul(mul(c[4], dx), dx), mul(mul(c[5], dy), dy)), mul(mul(c[6], dz), dz)),
                                        mul(mul(c[7], dx), dy)),
                                    mul(mul(c[8], dx), dz)),
                                mul(mul(c[9], dy), dz));
  const __m512d length = _mm512_sub_pd(s1, s0);
  const __mmask8 turnsAbove = above & greater(curvature, zero) & less(slope, zero) &
                              less(_mm512_sub_pd(zero, slope), mul(mul(two, curvature), length));
  const __mmask8 turnsBelow = below & less(curvature, zero) & greater(slope, zero) &
                              less(slope, mul(mul(_mm512_set1_pd(-2.0), curvature), length));
  const __mmask8 turnsBack = turnsAbove | turnsBelow;
  const __m512d offset = _mm512_mask_blend_pd(above, add(q0, h), _mm512_sub_pd(q0, h));
  const __mmask8 vertexBeyond = greater(mul(mul(four, curvature), offset), mul(slope, slope));
  return unsigned((above | below) & (__mmask8(~turnsBack) | vertexBeyond) & active);
}
ISOSPLINE_AVX512_END
#endif
}  // namespace

unsigned segmentsMissShell16(const CellShell& shell, const double* rays, const Vec3& cellOrigin, const double* t0,
                             const double* t1, unsigned lanes) {
  if (shell.halfWidthUnits == CellShell::kUnknown) return 0;
#ifdef ISOSPLINE_SHELL_AVX2
  if (floatPassIsa() == SimdIsa::Avx512)
    return byHalves(lanes, [&](unsigned first, unsigned eight) {
      return segmentsMissShellEightAvx512(shell, rays + first, cellOrigin, t0 + first, t1 + first, eight);
    });
#endif
  return byLane(lanes, [&](unsigned l) {
    return segmentMissesShell(shell, laneOrigin(rays, l, 16) - cellOrigin, laneDirection(rays, l, 16), t0[l], t1[l]);
  });
}

unsigned segmentsMissShell(const CellShell& shell, const Vec3* localOrigin, const Vec3* d, const double* t0,
                           const double* t1, int count) {
  if (shell.halfWidthUnits == CellShell::kUnknown) return 0;
#ifdef ISOSPLINE_SHELL_AVX2
  // The root finder's ISA (chosen once for the CPU, or forced: ISOSPLINE_ROOT_ISA), as the
  // four-lane clip beside it takes it: one switch for the callback's vector code.
  if (runsAvx2Paths(floatPassIsa())) return segmentsMissShellAvx2(shell, localOrigin, d, t0, t1, count);
#endif
  unsigned misses = 0;
  for (int l = 0; l < count; ++l) misses |= unsigned(segmentMissesShell(shell, localOrigin[l], d[l], t0[l], t1[l])) << l;
  return misses;
}

}  // namespace isospline
