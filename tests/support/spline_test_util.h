// Helpers shared by the reconstruction tests: volumes from lambdas, random volumes, and an
// independent reference for the interpolation spline (dense linear solve of the sampled-kernel
// system, no recursive filter).
#pragma once

#include <cmath>
#include <memory>
#include <random>
#include <vector>

#include "isospline/field/spline_field.h"
#include "isospline/volume/volume.h"
#include "support/reference_kernels.h"

namespace isospline::test {

template <class F>
std::shared_ptr<Volume> volumeFrom(const Dims& dims, F f) {
  auto v = std::make_shared<Volume>();
  v->allocate(dims);
  for (int64_t k = 0; k < dims[2]; ++k)
    for (int64_t j = 0; j < dims[1]; ++j)
      for (int64_t i = 0; i < dims[0]; ++i) v->at(i, j, k) = static_cast<float>(f(double(i), double(j), double(k)));
  return v;
}

inline std::shared_ptr<Volume> randomVolume(const Dims& dims, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> uni(-1.0f, 1.0f);
  auto v = std::make_shared<Volume>();
  v->allocate(dims);
  for (float& s : v->samples) s = uni(rng);
  return v;
}

inline int64_t foldReference(int64_t k, int64_t n, Boundary b) {
  if (n == 1) return 0;
  if (b == Boundary::Periodic) return ((k % n) + n) % n;
  while (k < 0 || k > n - 1) k = k < 0 ? -k : 2 * (n - 1) - k;
  return k;
}

// Solves sum_m c[fold(m)] b3(k - m) = s[k] (k = 0..n-1) by Gaussian elimination with pivoting.
inline std::vector<double> solveInterpolation(const std::vector<double>& s, Boundary b) {
  const int64_t n = static_cast<int64_t>(s.size());
  std::vector<std::vector<double>> a(n, std::vector<double>(n + 1, 0.0));
  for (int64_t k = 0; k < n; ++k) {
    for (int64_t m = k - 1; m <= k + 1; ++m) a[k][foldReference(m, n, b)] += bspline3(double(k - m));
    a[k][n] = s[k];
  }
  for (int64_t col = 0; col < n; ++col) {
    int64_t piv = col;
    for (int64_t r = col + 1; r < n; ++r)
      if (std::abs(a[r][col]) > std::abs(a[piv][col])) piv = r;
    std::swap(a[col], a[piv]);
    for (int64_t r = 0; r < n; ++r) {
      if (r == col) continue;
      const double f = a[r][col] / a[col][col];
      for (int64_t c = col; c <= n; ++c) a[r][c] -= f * a[col][c];
    }
  }
  std::vector<double> c(n);
  for (int64_t k = 0; k < n; ++k) c[k] = a[k][n] / a[k][k];
  return c;
}

// Reference 3-D coefficients: the 1-D solve along x, then y, then z (the system is separable).
inline std::vector<double> referenceCoefficients(const Volume& v, Boundary b, bool interpolate) {
  const Dims n = v.dims;
  std::vector<double> c(v.samples.begin(), v.samples.end());
  if (!interpolate) return c;
  auto at = [&](int64_t i, int64_t j, int64_t k) -> double& { return c[i + n[0] * (j + n[1] * k)]; };
  for (int axis = 0; axis < 3; ++axis) {
    const int o1 = (axis + 1) % 3, o2 = (axis + 2) % 3;
    for (int64_t p = 0; p < n[o1]; ++p)
      for (int64_t q = 0; q < n[o2]; ++q) {
        std::vector<double> line(n[axis]);
        int64_t idx[3];
        idx[o1] = p;
        idx[o2] = q;
        for (int64_t m = 0; m < n[axis]; ++m) {
          idx[axis] = m;
          line[m] = at(idx[0], idx[1], idx[2]);
        }
        line = solveInterpolation(line, b);
        for (int64_t m = 0; m < n[axis]; ++m) {
          idx[axis] = m;
          at(idx[0], idx[1], idx[2]) = line[m];
        }
      }
  }
  return c;
}

// f(p) = sum over all taps c[fold(m)] k(p - m), straight from the definition.
inline double referenceValue(const std::vector<double>& c, const Dims& n, Boundary b, const Kernel& kernel,
                             const Vec3& p) {
  double sum = 0;
  const int reach = static_cast<int>(kernel.support) + 1;
  for (int64_t mk = int64_t(std::floor(p.z)) - reach; mk <= int64_t(std::floor(p.z)) + reach; ++mk)
    for (int64_t mj = int64_t(std::floor(p.y)) - reach; mj <= int64_t(std::floor(p.y)) + reach; ++mj)
      for (int64_t mi = int64_t(std::floor(p.x)) - reach; mi <= int64_t(std::floor(p.x)) + reach; ++mi) {
        const double w = kernel.eval(p.x - mi) * kernel.eval(p.y - mj) * kernel.eval(p.z - mk);
        if (w == 0) continue;
        sum += w * c[foldReference(mi, n[0], b) +
                     n[0] * (foldReference(mj, n[1], b) + n[1] * foldReference(mk, n[2], b))];
      }
  return sum;
}

inline Vec3 randomPoint(std::mt19937& rng, const Vec3& lo, const Vec3& hi) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  return {lo.x + u(rng) * (hi.x - lo.x), lo.y + u(rng) * (hi.y - lo.y), lo.z + u(rng) * (hi.z - lo.z)};
}

}  // namespace isospline::test
