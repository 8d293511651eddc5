#include "isospline/core/check.h"

#include <cstdio>
#include <cstdlib>

namespace isospline::detail {

void checkFailed(const char* condition, const std::source_location& where) {
  std::fprintf(stderr, "isospline: internal error: CHECK(%s) failed at %s:%u in %s\n", condition,
               where.file_name(), unsigned(where.line()), where.function_name());
  std::fflush(stderr);
  std::abort();
}

}  // namespace isospline::detail
