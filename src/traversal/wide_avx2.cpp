// Wide-BVH kernels for AVX2: 8-wide nodes in one register; VEX-encoded 4-wide triangle tests.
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

#pragma GCC push_options
#pragma GCC target("avx2,bmi,bmi2,popcnt")
namespace hitscan::wide_avx2 {
#include "simd/vec_sse4.inl"
#include "simd/vec_avx.inl"
#include "simd/vec_pair16.inl"
#include "traversal/wide_kernel.inl"
#include "traversal/wide_packet.inl"

const WideKernels<4>& kernels4() { return kernels<4>; }
const WideKernels<8>& kernels8() { return kernels<8>; }
}  // namespace hitscan::wide_avx2
#pragma GCC pop_options
