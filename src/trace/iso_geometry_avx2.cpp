// The cells' callbacks for AVX2 CPUs without AVX-512 (core/cpu_features.h, KernelTarget::Avx2):
// the code of iso_geometry_kernels.h and the kernel headers it includes, compiled here for
// x86-64-v3 without FMA. The constructor registers them only where cpuRunsAvx2Kernels() holds
// and the AVX-512 ones do not run. No contraction into fused multiply-adds (CMakeLists.txt:
// -ffp-contract=off), so they give the baseline's bits (tests/trace/cpu_targets_test.py).
#include "iso_geometry_target_headers.h"

#if (defined(__x86_64__) || defined(__i386__)) && defined(__GNUC__)
// cpuRunsAvx2Kernels checks every one of these.
#pragma GCC push_options
#pragma GCC target("avx2,bmi,bmi2,lzcnt,popcnt,f16c,movbe")
#endif
#include "iso_geometry_kernels.h"

namespace isospline {

template void IsoGeometry::intersectCallback<KernelTarget::Avx2>(const RTCIntersectFunctionNArguments*);
template void IsoGeometry::occludedCallback<KernelTarget::Avx2>(const RTCOccludedFunctionNArguments*);

}  // namespace isospline

#if (defined(__x86_64__) || defined(__i386__)) && defined(__GNUC__)
#pragma GCC pop_options
#endif
