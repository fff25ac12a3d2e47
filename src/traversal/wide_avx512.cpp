// Wide-BVH kernels for AVX-512VL: the AVX2 kernel with compares straight into mask registers.
// The target region, not a per-file -m flag, confines the instruction set to the code defined
// here: inline functions of shared headers keep the baseline ISA wherever they are emitted.
#include <immintrin.h>

#include <cmath>
#include <cstdint>
#include <algorithm>
#include <cstring>
#include <limits>
#include <utility>
#include <vector>
#include <type_traits>

#include "geometry/aabb.hpp"
#include "geometry/triangle.hpp"
#include "layouts/bvhn.hpp"
#include "traversal/batch.hpp"
#include "traversal/ray_order.hpp"
#include "traversal/wide.hpp"

// GCC 12 warns inside its own avx512fintrin.h (the _mm512_undefined_ps of _mm512_set1_ps).
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC push_options
#pragma GCC target("avx512f,avx512vl,avx512bw,avx512dq,avx2,bmi,bmi2,popcnt")
namespace hitscan::wide_avx512 {
#define HITSCAN_VEC_AVX512_MASKS 1
#include "simd/vec_sse4.inl"
#include "simd/vec_avx.inl"
#include "simd/vec_avx512.inl"
#undef HITSCAN_VEC_AVX512_MASKS
#include "traversal/wide_kernel.inl"
#include "traversal/wide_packet.inl"

const WideKernels<4>& kernels4() { return kernels<4>; }
const WideKernels<8>& kernels8() { return kernels<8>; }
}  // namespace hitscan::wide_avx512
#pragma GCC pop_options
