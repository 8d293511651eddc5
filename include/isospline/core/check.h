// Invariants the code relies on, in the manner of pbrt-v4's check.h: CHECK holds in every build,
// DCHECK only in debug and sanitizer builds (ISOSPLINE_DCHECKS), so hot loops pay nothing in a
// release build. A failed check is a bug in isospline, never a user error: it prints the condition
// and where it failed, then aborts (user errors are isospline::Error, see error.h).
#pragma once

namespace isospline::detail {

// __FILE__/__LINE__/__func__ rather than std::source_location: clang 14 (the fuzz build) has no
// __builtin_source_location for libstdc++ 12's <source_location>.
[[noreturn]] void checkFailed(const char* condition, const char* file, unsigned line, const char* function);

}  // namespace isospline::detail

#define ISOSPLINE_CHECK(condition)                                                    \
  do {                                                                                \
    if (!(condition)) [[unlikely]]                                                    \
      ::isospline::detail::checkFailed(#condition, __FILE__, __LINE__, __func__);    \
  } while (false)

#if defined(ISOSPLINE_DCHECKS) || !defined(NDEBUG)
#define ISOSPLINE_DCHECK(condition) ISOSPLINE_CHECK(condition)
#else
// Not evaluated, but still compiled, so a DCHECK cannot rot in release builds.
#define ISOSPLINE_DCHECK(condition)   \
  do {                                \
    if (false) (void)sizeof(condition); \
  } while (false)
#endif

// The short names, for the library's .cpp files. Catch2 has a CHECK of its own, so headers (which
// tests include) use the ISOSPLINE_ names, and the test binary defines ISOSPLINE_NO_SHORT_CHECKS.
#ifndef ISOSPLINE_NO_SHORT_CHECKS
#define CHECK(condition) ISOSPLINE_CHECK(condition)
#define DCHECK(condition) ISOSPLINE_DCHECK(condition)
#endif
