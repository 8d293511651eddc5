// What the CPU running us can do, for the kernels chosen at start-up (the root finder's float pass
// and double contraction, the cell Bezier conversion): one answer for every caller.
#pragma once

namespace isospline {

// True when the CPU has AVX2 and this build can emit it (x86-64 with GCC or Clang), unless the
// environment sets ISOSPLINE_NO_AVX2 (for the tests of the baseline paths). Safe before main:
// static initialisers of other files call it.
bool cpuHasAvx2();

}  // namespace isospline
