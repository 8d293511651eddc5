#include "isospline/trace/iso_cell_shell.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "isospline/core/cpu_features.h"
#include "isospline/core/lane_vectors.h"
#include "isospline/trace/float_reject.h"
#include "isospline/trace/root_find.h"

#include "iso_cell_shell_kernels.h"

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

unsigned segmentsMissShell16(const CellShell& shell, const double* rays, const Vec3& cellOrigin, const double* t0,
                             const double* t1, unsigned lanes) {
  return iso_cell_shell_kernel::lanesMissShell16(shell, rays, cellOrigin, t0, t1, lanes);
}

unsigned segmentsMissShell(const CellShell& shell, const Vec3* localOrigin, const Vec3* d, const double* t0,
                           const double* t1, int count) {
  return iso_cell_shell_kernel::lanesMissShell(shell, localOrigin, d, t0, t1, count);
}

}  // namespace isospline
