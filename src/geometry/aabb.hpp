// Axis-aligned boxes: extend, centroid, surface area, and the robust slab test of Ize 2013
// ("Robust BVH Ray Traversal"): the far distance is scaled by 1 + 2*gamma(3) so that rounding
// never makes a ray miss a box that it crosses, which would leave holes in a watertight mesh.
#pragma once

#include <limits>

#include "geometry/vec.hpp"

namespace hitscan {

struct Aabb {
  Vec3f lo{std::numeric_limits<float>::infinity(), std::numeric_limits<float>::infinity(),
           std::numeric_limits<float>::infinity()};
  Vec3f hi{-std::numeric_limits<float>::infinity(), -std::numeric_limits<float>::infinity(),
           -std::numeric_limits<float>::infinity()};

  HITSCAN_INLINE void extend(Vec3f p) { lo = min(lo, p), hi = max(hi, p); }
  HITSCAN_INLINE void extend(const Aabb& b) { lo = min(lo, b.lo), hi = max(hi, b.hi); }
  HITSCAN_INLINE Vec3f extent() const { return hi - lo; }
  HITSCAN_INLINE Vec3f centroid() const { return (lo + hi) * 0.5f; }
  HITSCAN_INLINE bool empty() const { return lo.x > hi.x || lo.y > hi.y || lo.z > hi.z; }
  HITSCAN_INLINE float half_area() const {
    if (empty()) return 0.0f;
    const Vec3f e = extent();
    return e.x * e.y + e.y * e.z + e.z * e.x;
  }
  HITSCAN_INLINE bool contains(const Aabb& b) const {
    return lo.x <= b.lo.x && lo.y <= b.lo.y && lo.z <= b.lo.z && hi.x >= b.hi.x &&
           hi.y >= b.hi.y && hi.z >= b.hi.z;
  }
};

/// 1 + 2 * gamma(3) with gamma(n) = n*eps / (1 - n*eps), eps = 2^-24 (Ize 2013).
inline constexpr float robust_far_scale = 1.0f + 2.0f * (3.0f * 0x1p-24f) / (1.0f - 3.0f * 0x1p-24f);

/// Per-ray data for the slab test. A zero direction component gets a huge finite inverse of
/// the right sign instead of infinity, so that 0 * inf never produces a NaN.
struct BoxRay {
  Vec3f org;
  Vec3f inv_dir;

  static BoxRay make(Vec3f org, Vec3f dir) {
    auto safe_inverse = [](float d) {
      constexpr float tiny = 1e-30f;
      return std::abs(d) < tiny ? std::copysign(1.0f / tiny, d) : 1.0f / d;
    };
    return {org, {safe_inverse(dir.x), safe_inverse(dir.y), safe_inverse(dir.z)}};
  }
};

/// Slab test against [tmin, tmax]: true when the ray crosses the box there; t_near is then the
/// entry distance (clamped to tmin).
HITSCAN_INLINE bool intersect_box(const BoxRay& r, const Aabb& b, float tmin, float tmax,
                                  float& t_near) {
  const float tx0 = (b.lo.x - r.org.x) * r.inv_dir.x, tx1 = (b.hi.x - r.org.x) * r.inv_dir.x;
  const float ty0 = (b.lo.y - r.org.y) * r.inv_dir.y, ty1 = (b.hi.y - r.org.y) * r.inv_dir.y;
  const float tz0 = (b.lo.z - r.org.z) * r.inv_dir.z, tz1 = (b.hi.z - r.org.z) * r.inv_dir.z;
  t_near = std::max(std::max(std::min(tx0, tx1), std::min(ty0, ty1)),
                                std::max(std::min(tz0, tz1), tmin));
  const float t_far = std::min(std::min(std::max(tx0, tx1), std::max(ty0, ty1)),
                               std::max(tz0, tz1)) * robust_far_scale;
  return t_near <= std::min(t_far, tmax);
}

}  // namespace hitscan
