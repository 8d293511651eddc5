// The patch's value and gradient (bezier_patch.h): the kernels of bezier_patch_kernels.h for the
// x86-64 baseline, chosen for the CPU once.
#include "isospline/field/bezier_patch.h"

#include "bezier_patch_kernels.h"
#include "isospline/core/cpu_features.h"

namespace isospline {

using namespace bezier_patch_kernel;

namespace {
#ifdef ISOSPLINE_PATCH_AVX2
// Chosen once (cpuHasAvx2 is safe before main).
const bool kPatchAvx2 = cpuHasAvx2();
const bool kGradientsAvx512 = cpuHasAvx512();
#endif
}  // namespace

bool bezierPatchGradients([[maybe_unused]] const std::array<float, 64>& patch, [[maybe_unused]] int count,
                          [[maybe_unused]] const double* x, [[maybe_unused]] const double* y,
                          [[maybe_unused]] const double* z, [[maybe_unused]] double* gx,
                          [[maybe_unused]] double* gy, [[maybe_unused]] double* gz) {
#ifdef ISOSPLINE_PATCH_AVX2
  if (!kGradientsAvx512) return false;
  patchGradientsAvx512(patch, count, x, y, z, gx, gy, gz);
  return true;
#else
  return false;
#endif
}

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
