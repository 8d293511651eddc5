#include "isospline/core/cpu_features.h"

namespace isospline {

bool cpuHasAvx2() {
#if (defined(__x86_64__) || defined(__i386__)) && (defined(__GNUC__) || defined(__clang__))
  __builtin_cpu_init();  // needed when called before constructors run
  return __builtin_cpu_supports("avx2");
#else
  return false;
#endif
}

}  // namespace isospline
