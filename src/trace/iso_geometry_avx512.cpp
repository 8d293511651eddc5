// The cells' callbacks for AVX-512 CPUs (core/cpu_features.h, KernelTarget::Avx512): the code of
// iso_geometry_kernels.h and root_find_kernels.h, compiled here with the target below. The
// constructor registers them only where cpuRunsAvx512Kernels() holds, so the binary still runs on
// any x86-64.
//
// The headers of everything else come first, outside the pragma: their inline functions and the
// templates they define (the standard library's, Embree's, ours) stay compiled for the baseline,
// so the one copy of each that the link keeps is safe for every caller. Only the kernels, which
// have internal linkage or are instantiated for KernelTarget::Avx512 alone, come under it.
// No contraction into fused multiply-adds (CMakeLists.txt: -ffp-contract=off): the kernels give
// the baseline's bits (tests/trace/iso_geometry_test.cpp, "both targets").
#include <embree3/rtcore.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cfloat>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <optional>
#include <utility>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

#include "isospline/core/bit_count.h"
#include "isospline/core/cpu_features.h"
#include "isospline/core/lane_vectors.h"
#include "isospline/field/bezier_patch.h"
#include "isospline/field/patch_cache.h"
#include "isospline/trace/float_reject.h"
#include "isospline/trace/iso_cell_shell.h"
#include "isospline/trace/iso_geometry.h"
#include "isospline/trace/root_find.h"

#if (defined(__x86_64__) || defined(__i386__)) && defined(__GNUC__)
// x86-64-v4 without FMA: cpuRunsAvx512Kernels checks every one of these.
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
