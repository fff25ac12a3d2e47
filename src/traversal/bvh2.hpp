// Ordered front-to-back BVH2 traversal with early exit (pbrt style): at an inner node the
// child on the near side of the split axis, from the sign of the ray direction, is visited
// first and the other is pushed; a node whose box entry lies beyond the closest hit found so
// far is skipped; AnyHit returns at the first hit.
#pragma once

#include <span>

#include "layouts/bvh2.hpp"
#include "traversal/hit_policy.hpp"

namespace hitscan {

/// The kernel for rays whose dominant axis is KZ (see with_dominant_axis).
template <typename Policy, int KZ, typename Counters>
void trace_bvh2(const Bvh2& bvh, std::span<const Triangle> tris, const WatertightRay& wr,
                RayQuery& q, Counters& counters) {
  const BoxRay br = BoxRay::make(q.org, q.dir);
  const bool negative[3] = {q.dir.x < 0.0f, q.dir.y < 0.0f, q.dir.z < 0.0f};
  const Bvh2Node* nodes = bvh.nodes.data();

  std::uint32_t stack[bvh2_max_depth];
  std::size_t top = 0;
  std::uint32_t current = 0;
  for (;;) {
    const Bvh2Node& n = nodes[current];
    float t_near;
    counters.box();
    if (intersect_box(br, n.box, q.tmin, q.tmax, t_near)) {
      counters.node();
      if (!n.is_leaf()) {
        const bool far_first = negative[n.axis];  // the left child has the smaller centroids
        stack[top++] = far_first ? current + 1 : n.index;
        current = far_first ? n.index : current + 1;
        continue;
      }
      for (std::uint32_t k = n.index; k < n.index + n.count; ++k)
        if (test_triangle<Policy, KZ>(wr, tris[k], bvh.prim_ids[k], q, counters)) return;
    }
    if (top == 0) return;
    current = stack[--top];
  }
}

/// tris[k] is the triangle of bvh.prim_ids[k] (leaf order, for locality).
template <typename Policy, typename Counters>
void trace_bvh2(const Bvh2& bvh, std::span<const Triangle> tris, RayQuery& q, Counters& counters) {
  if (bvh.nodes.empty()) return;
  const WatertightRay wr = WatertightRay::make(q.org, q.dir);
  with_dominant_axis(wr, [&]<int KZ>() { trace_bvh2<Policy, KZ>(bvh, tris, wr, q, counters); });
}

}  // namespace hitscan
