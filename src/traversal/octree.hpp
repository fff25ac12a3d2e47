// Octree traversal after Revelles, Urena and Lastra 2000 ("An efficient parametric algorithm
// for octree traversal"): per axis, the ray parameters t0, tm, t1 at which it crosses a cell's
// near, middle and far planes give the first child it enters (the entry plane is the axis of
// the largest t0; another axis's bit is set when its tm lies before that entry) and the next
// one (leave through the axis of the smallest exit parameter; past the far plane, the cell is
// done). Directions are mirrored to positive per axis: child c of the mirrored ray is child
// c ^ a of the cell, a = the mask of negative direction components. At most 4 children are
// crossed, in order; they are pushed in reverse, so cells are visited front to back.
#pragma once

#include <algorithm>
#include <cmath>
#include <iterator>
#include <cstdint>
#include <limits>
#include <span>

#include "layouts/octree.hpp"
#include "traversal/hit_policy.hpp"

namespace hitscan {

namespace octree_detail {

struct Entry {
  std::uint32_t node;
  float t_entry, t_exit;  // the ray's parameters entering and leaving the cell
  Aabb cell;
};

/// Per-ray set-up. A zero direction component (or one so small that its inverse is infinite)
/// is "flat": the ray stays on the side of each plane that its origin is on, t0 = -inf and
/// t1 = +inf (never the entry or exit axis), and no plane of that axis is ever crossed, so no
/// 0 * inf = NaN is formed. An origin exactly on a middle plane goes to the lower child; the
/// triangles touching that plane are referenced on both sides.
struct OctreeRay {
  Vec3f org, inv;
  bool flat[3];
  unsigned negative = 0;  // the paper's "a": bit j set when dir[j] < 0 (flat axes: 0)

  static OctreeRay make(Vec3f org, Vec3f dir) {
    OctreeRay r;
    r.org = org;
    r.inv = {1.0f / dir.x, 1.0f / dir.y, 1.0f / dir.z};
    for (int j = 0; j < 3; ++j) {
      r.flat[j] = std::isinf(r.inv[j]);
      if (!r.flat[j] && dir[j] < 0.0f) r.negative |= 1u << j;
    }
    return r;
  }
};

/// t0 (entry plane) and t1 (exit plane) of the interval [lo, hi] along axis j; false when a
/// flat axis's origin lies outside it.
HITSCAN_INLINE bool slab(const OctreeRay& r, int j, float lo, float hi, float& t0, float& t1) {
  constexpr float inf = std::numeric_limits<float>::infinity();
  if (r.flat[j]) {
    t0 = -inf, t1 = inf;
    return r.org[j] >= lo && r.org[j] <= hi;
  }
  const bool neg = r.negative >> j & 1;
  t0 = ((neg ? hi : lo) - r.org[j]) * r.inv[j];
  t1 = ((neg ? lo : hi) - r.org[j]) * r.inv[j];
  return true;
}

/// Whether the clipped interval [max(t_entry, tmin), min(t_exit, tmax)] is non-empty.
HITSCAN_INLINE bool overlaps(float t_entry, float t_exit, float tmin, float tmax) {
  return std::max(t_entry, tmin) <= std::min(t_exit, tmax);
}

}  // namespace octree_detail

/// Mailbox of the triangles a ray has tested, direct-mapped by id: a triangle referenced by
/// several cells is tested once (the same test would give the same answer again), which
/// keeps the tests per ray below the triangle count even where many overlapping triangles
/// are copied to every cell along the ray (exactly so for meshes of up to this many
/// triangles). Power of two; a collision only costs a retest.
inline constexpr unsigned octree_mailbox_size = 2048;

namespace octree_detail {

/// One per thread, tagged by a ray number instead of cleared per ray (16 KB would cost more
/// to clear than a short ray costs to trace).
struct Mailbox {
  struct Slot {
    std::uint32_t ray = 0, id = 0;
  };
  Slot slots[octree_mailbox_size];
  std::uint32_t ray = 0;

  HITSCAN_INLINE void next_ray() {
    if (++ray == 0) {  // wrapped: forget every tag, and skip tag 0 (the empty one)
      std::fill(std::begin(slots), std::end(slots), Slot{});
      ray = 1;
    }
  }
  /// True when this ray has tested id already; else records it.
  HITSCAN_INLINE bool seen(std::uint32_t id) {
    Slot& s = slots[id & (octree_mailbox_size - 1)];
    if (s.ray == ray && s.id == id) return true;
    s = {ray, id};
    return false;
  }
};

inline thread_local Mailbox mailbox;

}  // namespace octree_detail

/// The kernel for rays whose dominant axis is KZ. tris[k] is the triangle of prim_ids[k].
/// Closest hit: after a leaf, a hit no farther than the leaf's exit ends the traversal (every
/// later cell lies beyond it); hits beyond the cell are kept and only shrink tmax.
template <typename Policy, int KZ, typename Counters>
void trace_octree(const Octree& tree, std::span<const Triangle> tris, const WatertightRay& wr,
                  RayQuery& q, Counters& counters) {
  using namespace octree_detail;
  constexpr float inf = std::numeric_limits<float>::infinity();
  const OctreeRay r = OctreeRay::make(q.org, q.dir);
  const OctreeNode* nodes = tree.nodes.data();

  Entry current{0, -inf, inf, tree.root};
  counters.box();
  for (int j = 0; j < 3; ++j) {
    float t0, t1;
    if (!slab(r, j, tree.root.lo[j], tree.root.hi[j], t0, t1)) return;
    current.t_entry = std::max(current.t_entry, t0);
    current.t_exit = std::min(current.t_exit, t1);
  }
  q.slack = box_slack(q.org, q.dir, tree.root);
  if (!overlaps(current.t_entry, current.t_exit, q.box_tmin(), q.box_tmax())) return;
  counters.node();

  Mailbox& tested = mailbox;
  tested.next_ray();

  Entry stack[octree_stack_size];
  std::size_t top = 0;
  for (;;) {
    const OctreeNode n = nodes[current.node];
    if (n.is_leaf()) {
      for (std::uint32_t k = n.index, end = n.index + n.count(); k < end; ++k) {
        const std::uint32_t id = tree.prim_ids[k];
        if (tested.seen(id)) continue;
        if (test_triangle<Policy, KZ>(wr, tris[k], id, q, counters)) return;
      }
      if (q.found() && q.box_tmax() <= current.t_exit) return;
    } else {
      const Aabb& cell = current.cell;
      float t0[3], tm[3], t1[3];
      for (int j = 0; j < 3; ++j) {
        const float mid = octree_mid(cell.lo[j], cell.hi[j]);
        slab(r, j, cell.lo[j], cell.hi[j], t0[j], t1[j]);  // the parent checked flat axes
        // A flat axis never crosses the middle plane: tm = +inf keeps the ray in the lower
        // (mirrored) half, -inf in the upper one, where its origin is.
        tm[j] = r.flat[j] ? (r.org[j] > mid ? -inf : inf) : (mid - r.org[j]) * r.inv[j];
      }
      // First child crossed: the entry is on the plane of the largest t0; the ray is already
      // past the middle plane of every axis whose tm lies before it.
      const float t_entry = std::max({t0[0], t0[1], t0[2]});
      unsigned child = 0;
      for (int j = 0; j < 3; ++j)
        if (r.flat[j] ? r.org[j] > octree_mid(cell.lo[j], cell.hi[j]) : tm[j] < t_entry)
          child |= 1u << j;
      Entry crossed[4];
      int count = 0;
      for (;;) {
        float enter = -inf, leave = inf;
        int exit_axis = 0;
        for (int j = 0; j < 3; ++j) {
          const bool upper = child >> j & 1;
          enter = std::max(enter, upper ? tm[j] : t0[j]);
          const float e = upper ? t1[j] : tm[j];
          if (e < leave) leave = e, exit_axis = j;
        }
        const unsigned c = child ^ r.negative;  // back from the mirrored ray to the cell
        if ((n.mask() >> c & 1) && overlaps(enter, leave, q.box_tmin(), q.box_tmax()))
          crossed[count++] = {n.child(int(c)), enter, leave, octree_child_box(cell, int(c))};
        // The next child is across the exit plane: done when that is the cell's far side.
        if ((child >> exit_axis & 1) || leave == inf) break;
        child |= 1u << exit_axis;
      }
      HITSCAN_ASSERT(top + count <= octree_stack_size);
      while (count > 0) stack[top++] = crossed[--count];
    }
    // Pop the next cell that the ray still crosses inside (tmin, closest hit so far).
    for (;;) {
      if (top == 0) return;
      current = stack[--top];
      if (overlaps(current.t_entry, current.t_exit, q.box_tmin(), q.box_tmax())) break;
    }
    counters.box();
    counters.node();
  }
}

template <typename Policy, typename Counters>
void trace_octree(const Octree& tree, std::span<const Triangle> tris, RayQuery& q,
                  Counters& counters) {
  const WatertightRay wr = WatertightRay::make(q.org, q.dir);
  with_dominant_axis(wr, [&]<int KZ>() { trace_octree<Policy, KZ>(tree, tris, wr, q, counters); });
}

}  // namespace hitscan
