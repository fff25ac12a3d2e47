// Hit policies shared by every kernel: a kernel is written once and templated on the policy.
// ClosestHit keeps shrinking tmax to the nearest hit; AnyHit stops at the first hit found;
// AllHits hands every hit to the query's HitSink, which decides how far the ray still goes.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include "geometry/aabb.hpp"
#include "geometry/triangle.hpp"

namespace hitscan {

struct ClosestHit {
  static constexpr bool stop_at_first_hit = false;
  static constexpr bool collects_all = false;
};
struct AnyHit {
  static constexpr bool stop_at_first_hit = true;
  static constexpr bool collects_all = false;
};
struct AllHits {
  static constexpr bool stop_at_first_hit = false;
  static constexpr bool collects_all = true;
};

struct RayQuery;
/// Where AllHits queries put their hits (query/all_hits.hpp), ray by ray: begin_ray, the
/// kernel's add() per hit, end_ray. add() may lower q.tmax: a ray asked for its k nearest
/// crossings needs nothing beyond the k-th found so far.
class HitSink {
 public:
  virtual void begin_ray() = 0;
  virtual void add(RayQuery& q, const TriangleHit& hit, std::uint32_t prim) = 0;
  virtual void end_ray(std::size_t ray, const RayQuery& q) = 0;

 protected:
  ~HitSink() = default;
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

/// The box tests' reach beyond the interval, as a share of the scene's extent seen from the
/// ray's origin (see box_slack). 2^-16 is some 256 float spacings: far beyond a triangle's
/// rounding in t, even for rays grazing it (no tree differed from naive on rays down to 1e-6
/// degrees off a triangle's plane). The reach costs work: boxes just behind the origin and
/// just beyond the closest hit are entered: a small share of the instructions (callgrind
/// against no slack: docs/results/README.md, issue 18, "Box slack").
inline constexpr float box_slack_share = 0x1p-16f;

/// How far beyond (tmin, tmax), in units of t, the box tests of a ray must reach so that no box
/// is culled whose triangle the watertight test hits inside the interval. A triangle's float t
/// is computed from its vertices' coordinates relative to the origin, so it carries an absolute
/// error of a few ulps of those coordinates (more for rays close to the triangle's plane),
/// while a box's entry and exit carry errors relative to themselves: on a flat (axis-aligned)
/// triangle, the entry of its own box can lie ulps beyond its t. Testing boxes against exactly
/// [tmin, tmax] then lost hits just below tmax, and of two coplanar faces kept the farther.
/// The slack is box_slack_share of the largest coordinate distance from the origin to the
/// scene's box, divided by the direction's largest component (t's units along that axis).
HITSCAN_INLINE float box_slack(Vec3f org, Vec3f dir, const Aabb& scene) {
  const Vec3f lo = scene.lo - org, hi = scene.hi - org;
  const float reach = std::max({std::abs(lo.x), std::abs(lo.y), std::abs(lo.z), std::abs(hi.x),
                                std::abs(hi.y), std::abs(hi.z)});
  const float d = std::max({std::abs(dir.x), std::abs(dir.y), std::abs(dir.z)});
  return reach / d * box_slack_share;
}

/// One ray's query state: the open interval, and the best hit found so far. Triangles are
/// accepted in (tmin, tmax) exactly; boxes are tested against [box_tmin(), box_tmax()], the
/// interval widened by slack (box_slack), which each kernel sets for its scene's box.
struct RayQuery {
  Vec3f org, dir;
  float tmin, tmax;  // tmax shrinks to the closest hit found so far
  float slack = 0.0f;
  TriangleHit hit{std::numeric_limits<float>::infinity(), 0.0f, 0.0f};
  std::uint32_t prim = std::numeric_limits<std::uint32_t>::max();
  HitSink* sink = nullptr;  // AllHits queries only
  std::uint32_t exclude = std::numeric_limits<std::uint32_t>::max();  // a triangle never reported

  bool found() const { return prim != std::numeric_limits<std::uint32_t>::max(); }
  HITSCAN_INLINE float box_tmin() const { return tmin - slack; }
  HITSCAN_INLINE float box_tmax() const { return tmax + slack; }
};

/// Records a hit in (q.tmin, q.tmax) of triangle id; returns true when the policy says stop.
/// The one place every kernel hands its hits to the policy.
template <typename Policy>
HITSCAN_INLINE bool record_hit(RayQuery& q, const TriangleHit& h, std::uint32_t id) {
  if (id == q.exclude) [[unlikely]] return false;
  if constexpr (Policy::collects_all) {
    q.sink->add(q, h, id);
    return false;
  } else {
    q.hit = h;
    q.prim = id;
    q.tmax = h.t;
    return Policy::stop_at_first_hit;
  }
}

/// Tests one triangle and records the hit; returns true when the policy says stop.
template <typename Policy, int KZ, typename Counters>
HITSCAN_INLINE bool test_triangle(const WatertightRay& wr, const Triangle& tri, std::uint32_t id,
                                  RayQuery& q, Counters& counters) {
  counters.triangle();
  TriangleHit h;
  if (!intersect_triangle<KZ>(wr, tri, q.tmin, q.tmax, h)) return false;
  return record_hit<Policy>(q, h, id);
}

}  // namespace hitscan
