// The only macros hitscan defines: an assertion that compiles away in release builds and a
// forced-inline hint for hot kernels. Under nvcc the hint also makes a function callable from
// device code (__host__ __device__), so that the geometry and traversal headers are compiled
// for the GPU (src/cuda/) and the CPU from one source; for the host compiler it is unchanged.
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

#if defined(__CUDACC__)
#define HITSCAN_INLINE __host__ __device__ __forceinline__
#else
#define HITSCAN_INLINE inline __attribute__((always_inline))
#endif
