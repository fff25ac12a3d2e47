// An Aabb held as two 4-float vectors (the GCC/Clang vector extension, so no ISA-specific
// code): extending it is one min and one max instruction instead of six scalar ones. Builders
// use it in their O(N) inner loops (binning, partitioning); layouts keep the plain Aabb.
#pragma once

#include <limits>

#include "geometry/aabb.hpp"

namespace hitscan {

using Float4 = float __attribute__((vector_size(16)));

HITSCAN_INLINE Float4 to_float4(Vec3f v) { return Float4{v.x, v.y, v.z, 0.0f}; }
HITSCAN_INLINE Float4 min4(Float4 a, Float4 b) { return a < b ? a : b; }
HITSCAN_INLINE Float4 max4(Float4 a, Float4 b) { return a > b ? a : b; }

struct Box4 {
  static constexpr float inf = std::numeric_limits<float>::infinity();
  Float4 lo{inf, inf, inf, inf};
  Float4 hi{-inf, -inf, -inf, -inf};

  HITSCAN_INLINE void extend(Vec3f p) {
    const Float4 v = to_float4(p);
    lo = min4(lo, v), hi = max4(hi, v);
  }
  HITSCAN_INLINE void extend(const Aabb& b) {
    lo = min4(lo, to_float4(b.lo)), hi = max4(hi, to_float4(b.hi));
  }
  HITSCAN_INLINE void extend(const Box4& b) { lo = min4(lo, b.lo), hi = max4(hi, b.hi); }
  HITSCAN_INLINE Aabb aabb() const {
    Aabb b;
    if (lo[0] <= hi[0]) b = {{lo[0], lo[1], lo[2]}, {hi[0], hi[1], hi[2]}};
    return b;
  }
  HITSCAN_INLINE float half_area() const { return aabb().half_area(); }
};

}  // namespace hitscan
