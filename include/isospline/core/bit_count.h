// The number of set bits of a word, inline on every x86-64: without -mpopcnt (the baseline this
// project builds for) std::popcount and __builtin_popcountll compile to a call of libgcc's
// __popcountdi2, which perf showed beside the packet callback and in marching cubes' edge counts.
#pragma once

#include <cstdint>

namespace isospline {

#if defined(__POPCNT__)
constexpr int bitCount(uint64_t w) { return __builtin_popcountll(w); }
#else
// The bit-sliced sum (Hacker's Delight, 5-1): pairs, nibbles, bytes, then one multiplication.
constexpr int bitCount(uint64_t w) {
  w = w - (w >> 1 & 0x5555555555555555ull);
  w = (w & 0x3333333333333333ull) + (w >> 2 & 0x3333333333333333ull);
  w = (w + (w >> 4)) & 0x0f0f0f0f0f0f0f0full;
  return int((w * 0x0101010101010101ull) >> 56);
}
#endif
static_assert(bitCount(0) == 0 && bitCount(0xffffu) == 16 && bitCount(~0ull) == 64 && bitCount(0x8000000000000001ull) == 2);

}  // namespace isospline
