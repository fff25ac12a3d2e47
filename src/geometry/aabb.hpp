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
  /// In double: a float half-area overflows for extents past about 1e19, which meshes may
  /// have; the tree metrics and the optimiser sum many of them.
  HITSCAN_INLINE double precise_half_area() const {
    if (empty()) return 0.0;
    const double x = double(hi.x) - lo.x, y = double(hi.y) - lo.y, z = double(hi.z) - lo.z;
    return x * y + y * z + z * x;
  }
  /// In double: a cell deep in a kd-tree or octree is a tiny share of the root's.
  HITSCAN_INLINE double volume() const {
    if (empty()) return 0.0;
    const Vec3f e = extent();
    return double(e.x) * double(e.y) * double(e.z);
  }
  /// Closed boxes: touching counts.
  HITSCAN_INLINE bool overlaps(const Aabb& b) const {
    return lo.x <= b.hi.x && lo.y <= b.hi.y && lo.z <= b.hi.z && b.lo.x <= hi.x &&
           b.lo.y <= hi.y && b.lo.z <= hi.z;
  }
  HITSCAN_INLINE bool contains(const Aabb& b) const {
    return lo.x <= b.lo.x && lo.y <= b.lo.y && lo.z <= b.lo.z && hi.x >= b.hi.x &&
           hi.y >= b.hi.y && hi.z >= b.hi.z;
  }
};

/// The two cells a split of `cell` at x[axis] = pos makes.
HITSCAN_INLINE void split_cell(const Aabb& cell, int axis, float pos, Aabb& left, Aabb& right) {
  left = cell, right = cell;
  (axis == 0 ? left.hi.x : axis == 1 ? left.hi.y : left.hi.z) = pos;
  (axis == 0 ? right.lo.x : axis == 1 ? right.lo.y : right.lo.z) = pos;
}

/// 1 + 2 * gamma(3) with gamma(n) = n*eps / (1 - n*eps), eps = 2^-24 (Ize 2013).
inline constexpr float robust_far_scale = 1.0f + 2.0f * (3.0f * 0x1p-24f) / (1.0f - 3.0f * 0x1p-24f);

/// The far scale for kernels that fold it into the inverse direction, (p - o) * (inv * scale):
/// one rounding more than (p - o) * inv * robust_far_scale, so the bound is taken with
/// gamma(5) instead of gamma(3), still conservative, and the box test saves a multiply per
/// plane (the wide kernels, wide_kernel.inl).
inline constexpr float robust_far_scale_folded =
    1.0f + 2.0f * (5.0f * 0x1p-24f) / (1.0f - 5.0f * 0x1p-24f);

/// Per-ray data for the slab test. A zero direction component gives an infinite inverse; the
/// 0 * inf = NaN of an origin lying exactly on a slab plane is then dropped by the NaN-ignoring
/// comparisons below, which counts the ray as inside that slab (conservative, never a hole).
struct BoxRay {
  Vec3f org;
  Vec3f inv_dir;
  bool negative[3];  // sign bit of the direction: picks the near and far planes per axis

  HITSCAN_INLINE static BoxRay make(Vec3f org, Vec3f dir) {
    return {org,
            {1.0f / dir.x, 1.0f / dir.y, 1.0f / dir.z},
            {std::signbit(dir.x), std::signbit(dir.y), std::signbit(dir.z)}};
  }
};

/// Slab test against [tmin, tmax]: true when the ray crosses the box there; t_near is then the
/// entry distance (clamped to tmin). Written as "x > t ? x : t" so that a NaN x is ignored.
/// This form also gives the exit distance t_far (clamped to tmax).
HITSCAN_INLINE bool intersect_box(const BoxRay& r, const Aabb& b, float tmin, float tmax,
                                  float& t_near, float& t_far) {
  float t0 = tmin, t1 = tmax;
  for (int axis = 0; axis < 3; ++axis) {
    const float lo = b.lo[axis], hi = b.hi[axis], o = r.org[axis], inv = r.inv_dir[axis];
    const float near = ((r.negative[axis] ? hi : lo) - o) * inv;
    const float far = ((r.negative[axis] ? lo : hi) - o) * inv * robust_far_scale;
    t0 = near > t0 ? near : t0;
    t1 = far < t1 ? far : t1;
  }
  t_near = t0, t_far = t1;
  return t0 <= t1;
}
HITSCAN_INLINE bool intersect_box(const BoxRay& r, const Aabb& b, float tmin, float tmax,
                                  float& t_near) {
  float t_far;
  return intersect_box(r, b, tmin, tmax, t_near, t_far);
}

}  // namespace hitscan
