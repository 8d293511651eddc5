#include "isospline/core/cpu_features.h"

#include <cstdlib>

namespace isospline {

bool cpuHasAvx2() {
#if (defined(__x86_64__) || defined(__i386__)) && (defined(__GNUC__) || defined(__clang__))
  // ISOSPLINE_NO_AVX2 (any value) turns the AVX2 paths chosen here off, so the tests can run the
  // baseline code on an AVX2 machine (tests/CMakeLists.txt, "baseline_isa").
  if (std::getenv("ISOSPLINE_NO_AVX2")) return false;
  __builtin_cpu_init();  // needed when called before constructors run
  return __builtin_cpu_supports("avx2");
#else
  return false;
#endif
}

bool cpuHasAvx512() {
#if (defined(__x86_64__) || defined(__i386__)) && (defined(__GNUC__) || defined(__clang__))
  // ISOSPLINE_NO_AVX512 (any value) turns the AVX-512 paths off, ISOSPLINE_NO_AVX2 these too.
  if (std::getenv("ISOSPLINE_NO_AVX512") || !cpuHasAvx2()) return false;
  return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq") &&
         __builtin_cpu_supports("avx512vl");
#else
  return false;
#endif
}

const char* kernelTargetName(KernelTarget target) {
  return target == KernelTarget::Avx512 ? "avx512" : target == KernelTarget::Avx2 ? "avx2" : "baseline";
}

bool cpuRunsAvx2Kernels() {
#if (defined(__x86_64__) || defined(__i386__)) && (defined(__GNUC__) || defined(__clang__))
  // The features of iso_geometry_avx2.cpp's `#pragma GCC target`, every one.
  return cpuHasAvx2() && __builtin_cpu_supports("bmi") && __builtin_cpu_supports("bmi2") &&
         __builtin_cpu_supports("lzcnt") && __builtin_cpu_supports("popcnt") && __builtin_cpu_supports("f16c") &&
         __builtin_cpu_supports("movbe");
#else
  return false;
#endif
}

bool cpuRunsAvx512Kernels() {
#if (defined(__x86_64__) || defined(__i386__)) && (defined(__GNUC__) || defined(__clang__))
  // The features of iso_geometry_avx512.cpp's `#pragma GCC target`, every one.
  return cpuRunsAvx2Kernels() && cpuHasAvx512() && __builtin_cpu_supports("avx512bw") &&
         __builtin_cpu_supports("avx512cd");
#else
  return false;
#endif
}

}  // namespace isospline
