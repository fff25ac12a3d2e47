// The only macros hitscan defines: an assertion that compiles away in release builds and a
// forced-inline hint for hot kernels.
#pragma once

#include <cstdio>
#include <cstdlib>

#if defined(NDEBUG)
#define HITSCAN_ASSERT(cond) ((void)0)
#else
#define HITSCAN_ASSERT(cond)                                                              \
  ((cond) ? (void)0                                                                       \
          : (std::fprintf(stderr, "%s:%d: assertion failed: %s\n", __FILE__, __LINE__, #cond), \
             std::abort()))
#endif

#define HITSCAN_INLINE inline __attribute__((always_inline))
