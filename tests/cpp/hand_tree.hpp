// A Bvh2 written by hand for the tests that check figures by hand (metrics, reinsertion): a
// leaf lists its prim ids, an inner node has two kids. The layout is the builders' (depth
// first, left child at parent + 1), each node's box the union of its prims' boxes.
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

#include "geometry/aabb.hpp"
#include "layouts/bvh2.hpp"

namespace hitscan::test {

struct Shape {
  std::vector<std::uint32_t> prims;
  std::vector<Shape> kids;
};
inline Shape leaf(std::vector<std::uint32_t> prims) { return {std::move(prims), {}}; }
inline Shape inner(Shape a, Shape b) { return {{}, {std::move(a), std::move(b)}}; }

inline Aabb add_shape(Bvh2& bvh, const Shape& s, const std::vector<Aabb>& boxes) {
  const auto at = static_cast<std::uint32_t>(bvh.nodes.size());
  bvh.nodes.emplace_back();
  Aabb box;
  if (s.kids.empty()) {
    bvh.nodes[at].index = static_cast<std::uint32_t>(bvh.prim_ids.size());
    bvh.nodes[at].count = static_cast<std::uint16_t>(s.prims.size());
    for (std::uint32_t id : s.prims) {
      bvh.prim_ids.push_back(id);
      box.extend(boxes[id]);
    }
  } else {
    box.extend(add_shape(bvh, s.kids[0], boxes));
    bvh.nodes[at].index = static_cast<std::uint32_t>(bvh.nodes.size());
    box.extend(add_shape(bvh, s.kids[1], boxes));
  }
  bvh.nodes[at].box = box;
  return box;
}

/// boxes[id]: the box of prim id.
inline Bvh2 hand_tree(const Shape& s, const std::vector<Aabb>& boxes) {
  Bvh2 bvh;
  add_shape(bvh, s, boxes);
  return bvh;
}

}  // namespace hitscan::test
