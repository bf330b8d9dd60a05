#pragma once
/// \file
/// DVS_ASSERT: internal invariants (tier 3 of the error design). On when DVS_ENABLE_ASSERT is
/// defined (the tests define it) or in debug builds; compiled out otherwise.
#include <cstdio>
#include <cstdlib>

#if defined(DVS_ENABLE_ASSERT) || !defined(NDEBUG)
#define DVS_ASSERT(condition)                                                                  \
  do {                                                                                         \
    if (!(condition)) {                                                                        \
      std::fprintf(stderr, "%s:%d: dvs internal invariant failed: %s\n", __FILE__, __LINE__, \
                   #condition);                                                                \
      std::abort();                                                                            \
    }                                                                                          \
  } while (false)
#else
#define DVS_ASSERT(condition) ((void)0)
#endif
