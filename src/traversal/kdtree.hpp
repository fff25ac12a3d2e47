// Front-to-back kd-tree traversal (the classic recursive ray traversal, with a stack): at an
// inner node the ray's current interval [near, far] in its cell is split at the distance d to
// the plane, and the ray descends into the near child only, the far child only, or both
// (near first, the far child pushed with [d, far]).
//
// Robustness: every plane is made a thin slab [split - tol, split + tol], tol = 2^-18 times the
// magnitude of the coordinates involved (the ray's origin and the root box): the left child
// gets the part of the interval where the ray is at x <= split + tol, the right child the part
// where it is at x >= split - tol. The slack covers the rounding of the plane distances (a ray
// through a cell edge must not skip a cell it touches) and, above all, the rounding of the
// watertight test: a ray starting on (or an ulp off) a triangle that lies in a split plane, or
// running inside that plane, can be reported by naive to hit it at a tiny positive t whatever
// side of the plane its cell is on, and the builder keeps such planar triangles on one side
// only. A zero direction component is the same rule with infinite distances: a parallel ray
// visits the side(s) its origin is within tol of, over its whole interval (where the origin
// lies exactly on a slab face, 0 * inf = NaN is read as "inside", as in the box test).
//
// Hits are never restricted to the cell (they only shrink tmax). A popped cell whose interval
// starts beyond the closest hit so far is skipped: after the leaf holding the closest hit, no
// later cell starting beyond it is visited, which ends the ray. The slabs make the intervals
// of adjacent cells overlap, so the stack is not sorted by entry distance: skip, not stop.
#pragma once

#include <algorithm>
#include <cmath>
#include <span>

#include "layouts/kdtree.hpp"
#include "traversal/hit_policy.hpp"

namespace hitscan {

namespace kd_detail {

inline constexpr float widen_share = robust_far_scale - 1.0f;  // 2 gamma(3)

HITSCAN_INLINE float magnitude(Vec3f v) {
  return std::max({std::abs(v.x), std::abs(v.y), std::abs(v.z)});
}

}  // namespace kd_detail

/// Mailboxing: a triangle referenced by several cells along a ray is tested once per ray
/// (testing it again could not change the result: tmax only shrinks). marks[id] == stamp means
/// "tested by this ray"; stamps grow with every ray, so marks left by earlier rays never match.
struct KdMailbox {
  std::uint32_t* marks;
  std::uint32_t stamp;

  HITSCAN_INLINE bool first_visit(std::uint32_t id) {
    if (marks[id] == stamp) return false;
    marks[id] = stamp;
    return true;
  }
};

/// The kernel for rays whose dominant axis is KZ. tris[k] is the triangle of tree.prim_ids[k].
template <typename Policy, int KZ, typename Counters>
void trace_kdtree(const KdTree& tree, std::span<const Triangle> tris, const WatertightRay& wr,
                  KdMailbox mailbox, RayQuery& q, Counters& counters) {
  const BoxRay br = BoxRay::make(q.org, q.dir);
  float near, far;
  counters.box();
  q.slack = box_slack(q.org, q.dir, tree.bounds);
  if (!intersect_box(br, tree.bounds, q.box_tmin(), q.box_tmax(), near, far)) return;
  // The entry widened down as the exit is up (robust_far_scale), by its magnitude: it lies
  // below 0 when the origin is inside (tmin - slack).
  near -= std::abs(near) * kd_detail::widen_share;
  const float tol = (kd_detail::magnitude(q.org) +
                     std::max(kd_detail::magnitude(tree.bounds.lo),
                              kd_detail::magnitude(tree.bounds.hi))) * 0x1p-18f;

  struct Entry {
    std::uint32_t node;
    float near, far;
  };
  Entry stack[kdtree_max_depth];
  std::size_t top = 0;
  const KdNode* nodes = tree.nodes.data();
  std::uint32_t current = 0;
  for (;;) {
    counters.node();
    const KdNode n = nodes[current];
    if (!n.is_leaf()) {
      // Both children's cells are clipped against the ray here, as a BVH tests both boxes.
      counters.box();
      counters.box();
      const int axis = n.axis();
      const float split = n.split(), o = br.org[axis], inv = br.inv_dir[axis];
      // Where the ray crosses the slab's faces (NaN for an origin on a face, parallel ray).
      const float t_below = (split - tol - o) * inv, t_above = (split + tol - o) * inv;
      const std::uint32_t left = n.left_child(), right = left + 1;
      float l0, l1, r0, r1;  // the children's intervals, written to read NaN as "inside"
      if (!br.negative[axis]) {  // towards +x: left first
        l0 = near, l1 = t_above < far ? t_above : far;
        r0 = t_below > near ? t_below : near, r1 = far;
      } else {
        l0 = t_above > near ? t_above : near, l1 = far;
        r0 = near, r1 = t_below < far ? t_below : far;
      }
      const bool enter_left = l0 <= l1 && l0 <= q.box_tmax();
      const bool enter_right = r0 <= r1 && r0 <= q.box_tmax();
      if (enter_left && enter_right) {
        HITSCAN_ASSERT(top < kdtree_max_depth);
        if (!br.negative[axis]) {
          stack[top++] = {right, r0, r1};
          current = left, near = l0, far = l1;
        } else {
          stack[top++] = {left, l0, l1};
          current = right, near = r0, far = r1;
        }
        continue;
      }
      if (enter_left || enter_right) {
        current = enter_left ? left : right;
        near = enter_left ? l0 : r0, far = enter_left ? l1 : r1;
        continue;
      }
    } else {
      for (std::uint32_t k = n.first(), end = n.first() + n.count(); k < end; ++k) {
        const std::uint32_t id = tree.prim_ids[k];
        if (mailbox.first_visit(id) && test_triangle<Policy, KZ>(wr, tris[k], id, q, counters))
          return;
      }
    }
    // The next cell that starts before the closest hit so far.
    for (;;) {
      if (top == 0) return;
      const Entry& e = stack[--top];
      if (e.near <= q.box_tmax()) {
        current = e.node, near = e.near, far = e.far;
        break;
      }
    }
  }
}

/// tris[k] is the triangle of tree.prim_ids[k] (leaf order, for locality); the mailbox has a
/// mark per triangle of the mesh and a stamp not used by any earlier ray.
template <typename Policy, typename Counters>
void trace_kdtree(const KdTree& tree, std::span<const Triangle> tris, KdMailbox mailbox,
                  RayQuery& q, Counters& counters) {
  if (tree.bounds.empty()) return;
  const WatertightRay wr = WatertightRay::make(q.org, q.dir);
  with_dominant_axis(wr, [&]<int KZ>() {
    trace_kdtree<Policy, KZ>(tree, tris, wr, mailbox, q, counters);
  });
}

}  // namespace hitscan
