// The float first pass's public functions (float_reject.h): the code of float_reject_kernels.h for
// the x86-64 baseline, and the choice of its ISA.
#include "isospline/trace/float_reject.h"

#include <cstdlib>
#include <cstring>

#include "isospline/core/cpu_features.h"
#include "float_reject_kernels.h"

namespace isospline {

using namespace float_reject_kernel;

const char* simdIsaName(SimdIsa isa) {
  return isa == SimdIsa::Avx512 ? "avx512" : isa == SimdIsa::Avx2 ? "avx2" : isa == SimdIsa::Sse2 ? "sse2" : "scalar";
}

namespace {

bool cpuHas(SimdIsa isa) {
  switch (isa) {
    case SimdIsa::Scalar:
      return true;
#ifdef ISOSPLINE_HAVE_SSE2
    case SimdIsa::Sse2:
      return true;
#endif
    case SimdIsa::Avx2:
      return cpuHasAvx2();
#ifdef ISOSPLINE_HAVE_AVX2_CLONE
    case SimdIsa::Avx512:
      return cpuHasAvx512();
#endif
    default:
      return false;
  }
}

SimdIsa chooseIsa() {
  const char* forced = std::getenv("ISOSPLINE_ROOT_ISA");
  for (SimdIsa isa : {SimdIsa::Scalar, SimdIsa::Sse2, SimdIsa::Avx2, SimdIsa::Avx512})
    if (forced && std::strcmp(forced, simdIsaName(isa)) == 0 && cpuHas(isa)) return isa;
  return cpuHas(SimdIsa::Avx512) ? SimdIsa::Avx512
         : cpuHas(SimdIsa::Avx2) ? SimdIsa::Avx2
         : cpuHas(SimdIsa::Sse2) ? SimdIsa::Sse2
                                 : SimdIsa::Scalar;
}

SimdIsa gIsa = chooseIsa();

}  // namespace

SimdIsa floatPassIsa() { return gIsa; }

FloatPassProof floatPassProof(const std::array<float, 64>& bezier, const SegmentBlossoms& blossoms,
                              double iso, std::array<double, 10>& coefficients) {
  return proveFloatPass(bezier, blossoms, iso, coefficients);
}

namespace detail {

bool setFloatPassIsa(SimdIsa isa) {
  if (!cpuHas(isa)) return false;
  gIsa = isa;
  return true;
}

FloatPassResult floatPass(const std::array<float, 64>& bezier, const SegmentBlossoms& blossoms,
                          double iso) {
  FloatPassResult result;
  KernelOutput out;
  double bound, maxDifference;
  result.boundValid = runFloatPass(bezier, blossoms, iso, out, bound, maxDifference);
  if (!result.boundValid) return result;
  for (int m = 0; m < 10; ++m) {
    result.scaledCoeffs[m] = out.scaled[m];
    result.scaledBound[m] = kScaledBinom9[m] * bound;
  }
  return result;
}

}  // namespace detail
}  // namespace isospline
