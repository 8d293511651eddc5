// The cells' callbacks for AVX-512 CPUs (core/cpu_features.h, KernelTarget::Avx512): the code of
// iso_geometry_kernels.h and the kernel headers it includes, compiled here for x86-64-v4 without
// FMA. The constructor registers them only where cpuRunsAvx512Kernels() holds, so the binary
// still runs on any x86-64. No contraction into fused multiply-adds (CMakeLists.txt:
// -ffp-contract=off), so they give the baseline's bits (tests/cmd/cli_test.sh,
// "render-isa-same-bits"; tests/trace/cpu_targets_test.py).
#include "iso_geometry_target_headers.h"

#if (defined(__x86_64__) || defined(__i386__)) && defined(__GNUC__)
// cpuRunsAvx512Kernels checks every one of these.
#pragma GCC push_options
#pragma GCC target("avx2,avx512f,avx512dq,avx512vl,avx512bw,avx512cd,bmi,bmi2,lzcnt,popcnt,f16c,movbe")
#endif
#include "iso_geometry_kernels.h"

namespace isospline {

template void IsoGeometry::intersectCallback<KernelTarget::Avx512>(const RTCIntersectFunctionNArguments*);
template void IsoGeometry::occludedCallback<KernelTarget::Avx512>(const RTCOccludedFunctionNArguments*);

}  // namespace isospline

#if (defined(__x86_64__) || defined(__i386__)) && defined(__GNUC__)
#pragma GCC pop_options
#endif
