// Hit policies shared by every kernel: a kernel is written once and templated on the policy.
// ClosestHit keeps shrinking tmax to the nearest hit; AnyHit stops at the first hit found.
#pragma once

#include <cstdint>
#include <limits>

#include "geometry/triangle.hpp"

namespace hitscan {

struct ClosestHit {
  static constexpr bool stop_at_first_hit = false;
};
struct AnyHit {
  static constexpr bool stop_at_first_hit = true;
};

/// Work counters, a template parameter of every kernel: NoCounters compiles to nothing, so the
/// uncounted kernels pay no branch for the counted ones.
struct NoCounters {
  HITSCAN_INLINE void node() {}
  HITSCAN_INLINE void box() {}
  HITSCAN_INLINE void triangle() {}
};
struct RayCounters {
  std::uint32_t nodes = 0, boxes = 0, triangles = 0;
  HITSCAN_INLINE void node() { ++nodes; }
  HITSCAN_INLINE void box() { ++boxes; }
  HITSCAN_INLINE void triangle() { ++triangles; }
};

/// One ray's query state: the open interval, and the best hit found so far.
struct RayQuery {
  Vec3f org, dir;
  float tmin, tmax;  // tmax shrinks to the closest hit found so far
  TriangleHit hit{std::numeric_limits<float>::infinity(), 0.0f, 0.0f};
  std::uint32_t prim = std::numeric_limits<std::uint32_t>::max();

  bool found() const { return prim != std::numeric_limits<std::uint32_t>::max(); }
};

/// Tests one triangle and records the hit; returns true when the policy says stop.
template <typename Policy, int KZ, typename Counters>
HITSCAN_INLINE bool test_triangle(const WatertightRay& wr, const Triangle& tri, std::uint32_t id,
                                  RayQuery& q, Counters& counters) {
  counters.triangle();
  TriangleHit h;
  if (!intersect_triangle<KZ>(wr, tri, q.tmin, q.tmax, h)) return false;
  q.hit = h;
  q.prim = id;
  q.tmax = h.t;
  return Policy::stop_at_first_hit;
}

}  // namespace hitscan
