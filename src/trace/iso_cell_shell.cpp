#include "isospline/trace/iso_cell_shell.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "isospline/trace/root_find.h"

namespace isospline {

namespace {
// The box's relative margin (iso_cell_box.cpp): far above the rounding of a degree-9 evaluation
// in double, far below anything visible.
constexpr double kRelativeMargin = 1e-9;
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

// design[n][t]: the tricubic Bernstein coefficient n = a + 4 (b + 4 c) of monomial t.
struct Design {
  double design[64][kTerms];
  double projection[kTerms][64];  // least squares: (A^T A)^-1 A^T
};

Design makeDesign() {
  Design d{};
  for (int n = 0; n < 64; ++n)
    for (int t = 0; t < kTerms; ++t)
      d.design[n][t] = elevated(kExponents[t][0], n % 4) * elevated(kExponents[t][1], n / 4 % 4) *
                       elevated(kExponents[t][2], n / 16);
  // Normal equations, solved by Gauss-Jordan with partial pivoting on [A^T A | A^T] (A^T A is
  // positive definite: the monomials are independent on the 4^3 grid).
  double m[kTerms][kTerms + 64];
  for (int i = 0; i < kTerms; ++i) {
    for (int j = 0; j < kTerms; ++j) {
      double s = 0;
      for (int n = 0; n < 64; ++n) s += d.design[n][i] * d.design[n][j];
      m[i][j] = s;
    }
    for (int n = 0; n < 64; ++n) m[i][kTerms + n] = d.design[n][i];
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
      for (int j = 0; j < kTerms + 64; ++j) m[i][j] -= f * m[col][j];
    }
  }
  for (int t = 0; t < kTerms; ++t)
    for (int n = 0; n < 64; ++n) d.projection[t][n] = m[t][kTerms + n];
  return d;
}

const Design& design() {
  static const Design d = makeDesign();
  return d;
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

CellShell isoCellShell(const std::array<float, 64>& bezier, double iso, const LocalBox& box) {
  double scale = std::abs(iso);
  for (float v : bezier) {
    if (!std::isfinite(v)) return CellShell{};
    scale = std::max(scale, double(std::abs(v)));
  }
  double q[64];
  subBoxControlNet(bezier, iso, box.lo, box.hi, q);
  const Design& fit = design();
  Quadratic k{};
  for (int t = 0; t < kTerms; ++t) {
    double s = 0;
    for (int n = 0; n < 64; ++n) s += fit.projection[t][n] * q[n];
    k[std::size_t(t)] = s;
  }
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
  Quadratic stored{};
  for (int t = 0; t < kTerms; ++t) {
    const double units = std::clamp(std::nearbyint(h[std::size_t(t)] / unit), -32767.0, 32767.0);
    shell.coefficients[std::size_t(t)] = int16_t(units);
    stored[std::size_t(t)] = units * double(unit);
  }
  // The stored quadratic back on the box, x = lo + width u, and its residual against the net at
  // every control point.
  const double lo[3] = {box.lo.x, box.lo.y, box.lo.z};
  const Quadratic onBox = substitute(stored, width, lo);
  double residual = 0;
  for (int n = 0; n < 64; ++n) {
    double v = 0;
    for (int t = 0; t < kTerms; ++t) v += fit.design[n][t] * onBox[std::size_t(t)];
    residual = std::max(residual, std::abs(q[n] - v));
  }
  // |grad Q|_1 over the cell (|x_i| <= 1).
  double gradientBound = 0;
  for (int i = 0; i < 3; ++i)
    gradientBound += std::abs(stored[std::size_t(1 + i)]) + 2 * std::abs(stored[std::size_t(4 + i)]) +
                     2 * std::abs(stored[std::size_t(7 + i)]);
  const double halfWidth = (residual + kRelativeMargin * scale) * (1 + 1e-6) + kShellPositionMargin * gradientBound;
  // In units, rounded up, plus one unit for the rounding of evaluating P (|c_t| <= 32767, |x| <= 2:
  // far below one unit).
  const double halfWidthUnits = std::ceil(halfWidth / unit) + 1;
  if (!(halfWidthUnits < CellShell::kUnknown)) return CellShell{};  // also NaN
  shell.halfWidthUnits = uint16_t(halfWidthUnits);
  return shell;
}

}  // namespace isospline
