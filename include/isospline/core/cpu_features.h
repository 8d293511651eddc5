// What the CPU running us can do, for the kernels chosen at start-up (the root finder's float pass
// and double contraction, the cell Bezier conversion): one answer for every caller.
#pragma once

namespace isospline {

// True when the CPU has AVX2 and this build can emit it (x86-64 with GCC or Clang), unless the
// environment sets ISOSPLINE_NO_AVX2 (for the tests of the baseline paths). Safe before main:
// static initialisers of other files call it.
bool cpuHasAvx2();
// True when the CPU has AVX-512 F, DQ and VL (Intel since Skylake-SP, AMD since Zen 4), this build
// can emit them, and neither ISOSPLINE_NO_AVX512 nor ISOSPLINE_NO_AVX2 is set. Safe before main.
bool cpuHasAvx512();

// The targets the cells' callbacks and everything they run are compiled for
// (src/trace/iso_geometry_kernels.h): the x86-64 baseline; AVX2 with the rest of x86-64-v3 but FMA
// (AVX2, BMI1, BMI2, LZCNT, POPCNT, F16C, MOVBE; src/trace/iso_geometry_avx2.cpp); and AVX-512 with
// the rest of x86-64-v4 but FMA (those and AVX-512 F, DQ, VL, BW, CD; iso_geometry_avx512.cpp).
// Each file compiles them with `#pragma GCC target` and no contraction, so all give the same bits. Beside the kernels that choose their own instructions (the float
// pass, the clip), the compiler then uses these features everywhere in the path and inlines the
// vector kernels into their callers: 2.3-2.5% off an implicit render for AVX-512, 2.8% for AVX2
// (docs/renderer.md, "Kernels per target").
enum class KernelTarget { Baseline, Avx2, Avx512 };
const char* kernelTargetName(KernelTarget target);  // "baseline", "avx2", "avx512"
// True when the CPU has every feature of KernelTarget::Avx2 and cpuHasAvx2 holds.
bool cpuRunsAvx2Kernels();
// True when the CPU has every feature of KernelTarget::Avx512 and cpuHasAvx512 holds.
bool cpuRunsAvx512Kernels();

// For the AVX-512 code that cpuHasAvx512 admits: its target attribute, [[ISOSPLINE_AVX512_TARGET]]
// (the features that function checks, and AVX2 so that AVX2 helpers inline into it), and a pair
// of markers to put around it: GCC 12's AVX-512 headers pass _mm512_undefined_* values, which
// -Wuninitialized flags at -O3 (GCC bug 105593, fixed in GCC 13).
#define ISOSPLINE_AVX512_TARGET gnu::target("avx2,avx512f,avx512dq,avx512vl")
#define ISOSPLINE_AVX512_BEGIN                                     \
  _Pragma("GCC diagnostic push") _Pragma("GCC diagnostic ignored \"-Wuninitialized\"") \
      _Pragma("GCC diagnostic ignored \"-Wmaybe-uninitialized\"")
#define ISOSPLINE_AVX512_END _Pragma("GCC diagnostic pop")

}  // namespace isospline
