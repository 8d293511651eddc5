#include "isospline/field/bezier_patch.h"

#include "isospline/core/cpu_features.h"

#if (defined(__x86_64__) || defined(__i386__)) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>
#endif

namespace isospline {
namespace {

// B_a(x) and B'_a(x) for the cubic Bernstein basis, B'_a = 3 (B^2_{a-1} - B^2_a):
//   B'_0 = -3 (1-x)^2, B'_1 = 3 (1-x) (1-3x), B'_2 = 3 x (2-3x), B'_3 = 3 x^2.
struct CubicBernstein {
  double w[4], d[4];
};
inline CubicBernstein cubicBernstein(double x) {
  const double xc = 1 - x;
  return {{xc * xc * xc, 3 * x * xc * xc, 3 * x * x * xc, x * x * x},
          {-3 * xc * xc, 3 * xc * (1 - 3 * x), 3 * x * (2 - 3 * x), 3 * x * x}};
}

// The contraction z, then y, then x, every inner loop over the four x points a (one AVX2 vector
// of doubles, two SSE2 ones): z gives the value rows V and their z-derivative rows Dz per y
// index b; y gives Vy, its y-derivative Dy and Dz's y-sum; x ends each in one dot product.
// 128 + 48 + 16 multiply-adds.
[[gnu::always_inline]] inline FieldSample patchSampleBody(const std::array<float, 64>& patch, const Vec3& local) {
  const CubicBernstein bx = cubicBernstein(local.x), by = cubicBernstein(local.y), bz = cubicBernstein(local.z);
  double value[4][4], zSlope[4][4];  // [b][a]
  for (int b = 0; b < 4; ++b)
    for (int a = 0; a < 4; ++a) {
      double v = 0, dz = 0;
      for (int c = 0; c < 4; ++c) {
        const double p = patch[std::size_t(a + 4 * (b + 4 * c))];
        v += bz.w[c] * p;
        dz += bz.d[c] * p;
      }
      value[b][a] = v;
      zSlope[b][a] = dz;
    }
  double vy[4], dy[4], dzy[4];  // [a]
  for (int a = 0; a < 4; ++a) {
    double v = 0, d = 0, z = 0;
    for (int b = 0; b < 4; ++b) {
      v += by.w[b] * value[b][a];
      d += by.d[b] * value[b][a];
      z += by.w[b] * zSlope[b][a];
    }
    vy[a] = v;
    dy[a] = d;
    dzy[a] = z;
  }
  FieldSample s;
  double gx = 0, gy = 0, gz = 0;
  for (int a = 0; a < 4; ++a) {
    s.value += bx.w[a] * vy[a];
    gx += bx.d[a] * vy[a];
    gy += bx.w[a] * dy[a];
    gz += bx.w[a] * dzy[a];
  }
  s.gradient = {gx, gy, gz};
  return s;
}

#if (defined(__x86_64__) || defined(__i386__)) && (defined(__GNUC__) || defined(__clang__))
#define ISOSPLINE_PATCH_AVX2 1
// patchSampleBody with the four x points a as the lanes of one vector, written out: GCC's own
// vectorisation of the body took 315 instructions (BM_BezierPatchGradient 19.7 ns), the transposed
// x stage below about half. Every lane performs the body's operations in its order, the x sums
// included (the transpose gives lane a of the four products to one vector, added in order a), so
// the same bits (tested).
[[gnu::target("avx2")]] FieldSample patchSampleAvx2(const std::array<float, 64>& patch, const Vec3& local) {
  const CubicBernstein bx = cubicBernstein(local.x), by = cubicBernstein(local.y), bz = cubicBernstein(local.z);
  const __m256d zero = _mm256_setzero_pd();
  __m256d value[4], zSlope[4];  // [b], lanes a
  for (int b = 0; b < 4; ++b) {
    __m256d v = zero, dz = zero;
    for (int c = 0; c < 4; ++c) {
      const __m256d row = _mm256_cvtps_pd(_mm_loadu_ps(&patch[std::size_t(4 * (b + 4 * c))]));
      v = _mm256_add_pd(v, _mm256_mul_pd(_mm256_set1_pd(bz.w[c]), row));
      dz = _mm256_add_pd(dz, _mm256_mul_pd(_mm256_set1_pd(bz.d[c]), row));
    }
    value[b] = v;
    zSlope[b] = dz;
  }
  __m256d vy = zero, dy = zero, dzy = zero;
  for (int b = 0; b < 4; ++b) {
    const __m256d w = _mm256_set1_pd(by.w[b]);
    vy = _mm256_add_pd(vy, _mm256_mul_pd(w, value[b]));
    dy = _mm256_add_pd(dy, _mm256_mul_pd(_mm256_set1_pd(by.d[b]), value[b]));
    dzy = _mm256_add_pd(dzy, _mm256_mul_pd(w, zSlope[b]));
  }
  const __m256d wx = _mm256_loadu_pd(bx.w), dx = _mm256_loadu_pd(bx.d);
  // Products (value, d/dx, d/dy, d/dz) per lane a, transposed to one vector per a.
  const __m256d p0 = _mm256_mul_pd(wx, vy), p1 = _mm256_mul_pd(dx, vy), p2 = _mm256_mul_pd(wx, dy),
                p3 = _mm256_mul_pd(wx, dzy);
  const __m256d lo01 = _mm256_unpacklo_pd(p0, p1), hi01 = _mm256_unpackhi_pd(p0, p1);  // (p0a, p1a) pairs
  const __m256d lo23 = _mm256_unpacklo_pd(p2, p3), hi23 = _mm256_unpackhi_pd(p2, p3);
  const __m256d t0 = _mm256_permute2f128_pd(lo01, lo23, 0x20), t1 = _mm256_permute2f128_pd(hi01, hi23, 0x20);
  const __m256d t2 = _mm256_permute2f128_pd(lo01, lo23, 0x31), t3 = _mm256_permute2f128_pd(hi01, hi23, 0x31);
  const __m256d sums = _mm256_add_pd(_mm256_add_pd(_mm256_add_pd(_mm256_add_pd(zero, t0), t1), t2), t3);
  alignas(32) double out[4];
  _mm256_store_pd(out, sums);
  FieldSample s;
  s.value = out[0];
  s.gradient = {out[1], out[2], out[3]};
  return s;
}
// Chosen once (cpuHasAvx2 is safe before main).
const bool kPatchAvx2 = cpuHasAvx2();
#endif

}  // namespace

namespace detail {
FieldSample bezierPatchSampleBaseline(const std::array<float, 64>& patch, const Vec3& local) {
  return patchSampleBody(patch, local);
}
bool bezierPatchSampleAvx2([[maybe_unused]] const std::array<float, 64>& patch, [[maybe_unused]] const Vec3& local,
                           [[maybe_unused]] FieldSample& out) {
#ifdef ISOSPLINE_PATCH_AVX2
  if (!kPatchAvx2) return false;
  out = patchSampleAvx2(patch, local);
  return true;
#else
  return false;
#endif
}
}  // namespace detail

FieldSample bezierPatchSample(const std::array<float, 64>& patch, const Vec3& local) {
#ifdef ISOSPLINE_PATCH_AVX2
  if (kPatchAvx2) return patchSampleAvx2(patch, local);
#endif
  return patchSampleBody(patch, local);
}

}  // namespace isospline
