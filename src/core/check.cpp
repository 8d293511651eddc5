#include "isospline/core/check.h"

#include <cstdio>
#include <cstdlib>

namespace isospline::detail {

void checkFailed(const char* condition, const char* file, unsigned line, const char* function) {
  std::fprintf(stderr, "isospline: internal error: CHECK(%s) failed at %s:%u in %s\n", condition, file, line, function);
  std::fflush(stderr);
  std::abort();
}

}  // namespace isospline::detail
