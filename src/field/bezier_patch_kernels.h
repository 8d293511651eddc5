// The patch's value and gradient kernels (bezier_patch.h), for the files that compile them:
// bezier_patch.cpp for the x86-64 baseline, whose public functions choose among them, and the
// cells' callbacks compiled for AVX2 and AVX-512 (src/trace/iso_geometry_kernels.h;
// core/cpu_features.h, KernelTarget), which call the AVX2 and AVX-512 ones directly. Internal linkage: each file has
// its own copy, compiled for its own target and inlined into its own callers.
#pragma once

#include <algorithm>

#include "isospline/core/cpu_features.h"
#include "isospline/field/bezier_patch.h"

#if (defined(__x86_64__) || defined(__i386__)) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>
#endif

// A file that includes this header runs only some of these helpers.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"

namespace isospline::bezier_patch_kernel {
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
#endif

#ifdef ISOSPLINE_PATCH_AVX2
ISOSPLINE_AVX512_BEGIN
// cubicBernstein per lane: the same products in the same order.
struct CubicBernsteinLanes {
  __m512d w[4], d[4];
};
[[ISOSPLINE_AVX512_TARGET]] inline CubicBernsteinLanes cubicBernsteinLanes(__m512d x) {
  const __m512d one = _mm512_set1_pd(1.0), three = _mm512_set1_pd(3.0), minusThree = _mm512_set1_pd(-3.0);
  const __m512d xc = _mm512_sub_pd(one, x), x3 = _mm512_mul_pd(three, x);
  CubicBernsteinLanes b;
  // xc * xc * xc, 3 * x * xc * xc, 3 * x * x * xc, x * x * x (left to right)
  b.w[0] = _mm512_mul_pd(_mm512_mul_pd(xc, xc), xc);
  b.w[1] = _mm512_mul_pd(_mm512_mul_pd(x3, xc), xc);
  b.w[2] = _mm512_mul_pd(_mm512_mul_pd(x3, x), xc);
  b.w[3] = _mm512_mul_pd(_mm512_mul_pd(x, x), x);
  // -3 * xc * xc, 3 * xc * (1 - 3 * x), 3 * x * (2 - 3 * x), 3 * x * x
  b.d[0] = _mm512_mul_pd(_mm512_mul_pd(minusThree, xc), xc);
  b.d[1] = _mm512_mul_pd(_mm512_mul_pd(three, xc), _mm512_sub_pd(one, x3));
  b.d[2] = _mm512_mul_pd(x3, _mm512_sub_pd(_mm512_set1_pd(2.0), x3));
  b.d[3] = _mm512_mul_pd(x3, x);
  return b;
}

// patchSampleBody's gradient for eight points, one a lane (`p`: the control points in double).
[[ISOSPLINE_AVX512_TARGET]] inline void patchGradientsEight(const double (&p)[64], __m512d x, __m512d y, __m512d z,
                                                          __m512d& gx, __m512d& gy, __m512d& gz) {
  const CubicBernsteinLanes bx = cubicBernsteinLanes(x), by = cubicBernsteinLanes(y), bz = cubicBernsteinLanes(z);
  const __m512d zero = _mm512_setzero_pd();
  // Every sum starts from +0, as patchSampleBody's (so a sum of signed zeros rounds alike).
  __m512d vy[4], dy[4], dzy[4];
  for (int a = 0; a < 4; ++a) vy[a] = dy[a] = dzy[a] = zero;
  for (int b = 0; b < 4; ++b)
    for (int a = 0; a < 4; ++a) {
      __m512d v = zero, dz = zero;
      for (int c = 0; c < 4; ++c) {
        const __m512d point = _mm512_set1_pd(p[a + 4 * (b + 4 * c)]);
        v = _mm512_add_pd(v, _mm512_mul_pd(bz.w[c], point));
        dz = _mm512_add_pd(dz, _mm512_mul_pd(bz.d[c], point));
      }
      // The y sums over b, in increasing b as patchSampleBody's.
      vy[a] = _mm512_add_pd(vy[a], _mm512_mul_pd(by.w[b], v));
      dy[a] = _mm512_add_pd(dy[a], _mm512_mul_pd(by.d[b], v));
      dzy[a] = _mm512_add_pd(dzy[a], _mm512_mul_pd(by.w[b], dz));
    }
  gx = gy = gz = zero;
  for (int a = 0; a < 4; ++a) {
    gx = _mm512_add_pd(gx, _mm512_mul_pd(bx.d[a], vy[a]));
    gy = _mm512_add_pd(gy, _mm512_mul_pd(bx.w[a], dy[a]));
    gz = _mm512_add_pd(gz, _mm512_mul_pd(bx.w[a], dzy[a]));
  }
}

[[ISOSPLINE_AVX512_TARGET]] void patchGradientsAvx512(const std::array<float, 64>& patch, int count, const double* x,
                                                    const double* y, const double* z, double* gx, double* gy,
                                                    double* gz) {
  alignas(64) double p[64];
  for (int i = 0; i < 64; ++i) p[i] = patch[std::size_t(i)];
  for (int first = 0; first < count; first += 8) {
    const __mmask8 lanes = __mmask8((1u << std::min(8, count - first)) - 1);
    __m512d lx = _mm512_maskz_loadu_pd(lanes, x + first), ly = _mm512_maskz_loadu_pd(lanes, y + first),
            lz = _mm512_maskz_loadu_pd(lanes, z + first);
    __m512d rx, ry, rz;
    patchGradientsEight(p, lx, ly, lz, rx, ry, rz);
    _mm512_mask_storeu_pd(gx + first, lanes, rx);
    _mm512_mask_storeu_pd(gy + first, lanes, ry);
    _mm512_mask_storeu_pd(gz + first, lanes, rz);
  }
}
ISOSPLINE_AVX512_END
#endif

}  // namespace
}  // namespace isospline::bezier_patch_kernel

#pragma GCC diagnostic pop
