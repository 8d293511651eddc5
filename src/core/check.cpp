#include "isospline/core/check.h"

#include <cstdio>
#include <cstdlib>

namespace isospline::detail {

void checkFailed(const char* condition, const char* file, int line, const char* function) {
  std::fprintf(stderr, "isospline: internal error: CHECK(%s) failed at %s:%d in %s\n", condition, file, line,
               function);
  std::fflush(stderr);
  std::abort();
}

}  // namespace isospline::detail
