// Ordered front-to-back BVH2 traversal with early exit: at an inner node both children's
// boxes are tested, the nearer child is visited first and the other pushed with its entry
// distance; a node whose box entry lies beyond the closest hit found so far is skipped;
// AnyHit returns at the first hit. The walk itself (walk_bvh2) also serves the top level of
// instanced scenes, whose leaves are instances.
#pragma once

#include <span>

#include "layouts/bvh2.hpp"
#include "traversal/hit_policy.hpp"

namespace hitscan {

/// The ordered walk every BVH2 traversal shares: both children's boxes are tested at their
/// parent, so a missed child is never fetched or pushed; the nearer child (by entry
/// distance) is visited first, the other is pushed with its entry distance and skipped when
/// popped if a hit closer than that has been found meanwhile (q.tmax, which leaf lowers).
/// leaf(node) tests a leaf's primitives and returns true to stop the walk. Sets q.slack for
/// the tree's root box.
template <typename Counters, typename Leaf>
HITSCAN_INLINE void walk_bvh2(const Bvh2& bvh, const BoxRay& br, RayQuery& q, Counters& counters,
                              Leaf&& leaf) {
  const Bvh2Node* nodes = bvh.nodes.data();
  float t_root;
  counters.box();
  q.slack = box_slack(q.org, q.dir, nodes[0].box);
  if (!intersect_box(br, nodes[0].box, q.box_tmin(), q.box_tmax(), t_root)) return;
  counters.node();

  struct Entry {
    std::uint32_t node;
    float t_near;
  };
  Entry stack[bvh2_max_depth];
  std::size_t top = 0;
  std::uint32_t current = 0;
  for (;;) {
    const Bvh2Node& n = nodes[current];
    if (!n.is_leaf()) {
      const std::uint32_t left = current + 1, right = n.index;
      float t_left, t_right;
      counters.box();
      counters.box();
      const float t0 = q.box_tmin(), t1 = q.box_tmax();
      const bool hit_left = intersect_box(br, nodes[left].box, t0, t1, t_left);
      const bool hit_right = intersect_box(br, nodes[right].box, t0, t1, t_right);
      if (hit_left && hit_right) {
        counters.node();
        counters.node();
        const bool left_first = t_left <= t_right;
        stack[top++] = left_first ? Entry{right, t_right} : Entry{left, t_left};
        current = left_first ? left : right;
        continue;
      }
      if (hit_left || hit_right) {
        counters.node();
        current = hit_left ? left : right;
        continue;
      }
    } else if (leaf(n)) {
      return;
    }
    // Pop the next node whose box the ray still enters before the closest hit so far.
    for (;;) {
      if (top == 0) return;
      const Entry e = stack[--top];
      if (e.t_near <= q.box_tmax()) {
        current = e.node;
        break;
      }
    }
  }
}

/// The kernel for rays whose dominant axis is KZ (see with_dominant_axis).
template <typename Policy, int KZ, typename Counters>
void trace_bvh2(const Bvh2& bvh, std::span<const Triangle> tris, const WatertightRay& wr,
                RayQuery& q, Counters& counters) {
  walk_bvh2(bvh, BoxRay::make(q.org, q.dir), q, counters, [&](const Bvh2Node& n) {
    for (std::uint32_t k = n.index; k < n.index + n.count; ++k)
      if (test_triangle<Policy, KZ>(wr, tris[k], bvh.prim_ids[k], q, counters)) return true;
    return false;
  });
}

/// tris[k] is the triangle of bvh.prim_ids[k] (leaf order, for locality).
template <typename Policy, typename Counters>
void trace_bvh2(const Bvh2& bvh, std::span<const Triangle> tris, RayQuery& q, Counters& counters) {
  if (bvh.nodes.empty()) return;
  const WatertightRay wr = WatertightRay::make(q.org, q.dir);
  with_dominant_axis(wr, [&]<int KZ>() { trace_bvh2<Policy, KZ>(bvh, tris, wr, q, counters); });
}

}  // namespace hitscan
