// Wide-BVH kernels for the reference: plain C++ loops, whatever the compiler makes of them.
// Compiled for the baseline instruction set, like the rest of the library.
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

namespace hitscan::wide_scalar {
#include "simd/vec_scalar.inl"
#include "traversal/wide_kernel.inl"
#include "traversal/wide_packet.inl"

const WideKernels<4>& kernels4() { return kernels<4>; }
const WideKernels<8>& kernels8() { return kernels<8>; }
}  // namespace hitscan::wide_scalar
