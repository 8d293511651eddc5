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

}  // namespace isospline
