// Wide-BVH kernels for the reference: plain C++ loops, whatever the compiler makes of them.
// The target region, not a per-file -m flag, confines the instruction set to the code defined
// here: inline functions of shared headers keep the baseline ISA wherever they are emitted.
#include <immintrin.h>

#include <cstdint>
#include <type_traits>

#include "geometry/aabb.hpp"
#include "geometry/triangle.hpp"
#include "layouts/bvhn.hpp"
#include "traversal/batch.hpp"
#include "traversal/wide.hpp"

namespace hitscan::wide_scalar {
#include "simd/vec_scalar.inl"
#include "traversal/wide_kernel.inl"

const WideKernels<4>& kernels4() { return kernels<4>; }
const WideKernels<8>& kernels8() { return kernels<8>; }
}  // namespace hitscan::wide_scalar
