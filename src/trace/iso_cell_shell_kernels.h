// The shell tests of a callback's lanes (segmentsMissShell16 and segmentsMissShell of
// iso_cell_shell.h, lanesMissShell16 and lanesMissShell here), for the files that compile them:
// iso_cell_shell.cpp for the x86-64 baseline, and the cells' callbacks (iso_geometry_kernels.h),
// for each KernelTarget (core/cpu_features.h). Internal linkage: each file has its own copy,
// compiled for its own target and inlined into its own callers.
#pragma once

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

// A file that includes this header runs only some of these helpers.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"

namespace isospline::iso_cell_shell_kernel {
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
unsigned lanesMissShell16(const CellShell& shell, const double* rays, const Vec3& cellOrigin, const double* t0,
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

unsigned lanesMissShell(const CellShell& shell, const Vec3* localOrigin, const Vec3* d, const double* t0,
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

}  // namespace
}  // namespace isospline::iso_cell_shell_kernel

#pragma GCC diagnostic pop
