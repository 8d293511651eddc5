#include "isospline/field/bezier_patch.h"

#include "isospline/core/cpu_features.h"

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
[[gnu::target("avx2")]] FieldSample patchSampleAvx2(const std::array<float, 64>& patch, const Vec3& local) {
  return patchSampleBody(patch, local);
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
