#include "layouts/bvh2.hpp"

#include <algorithm>
#include <utility>

#include "layouts/tree_shape.hpp"

namespace hitscan {

bool bounds_reference(const Aabb& leaf, const Aabb& prim, References references) {
  if (references == References::unique) return leaf.contains(prim);
  return leaf.overlaps(prim);
}

std::size_t Bvh2::leaf_count() const { return count_leaves(nodes); }

std::size_t Bvh2::depth() const {
  // Left child next to its parent, right child at index (layouts/bvh2.hpp).
  return tree_depth(nodes, [](std::uint32_t i, const Bvh2Node& n, auto visit) {
    visit(i + 1), visit(n.index);
  });
}

std::string Bvh2::validate(std::size_t prim_count, const std::vector<Aabb>& prim_boxes,
                           References references) const {
  if (nodes.empty()) return prim_count == 0 ? "" : "no nodes";
  std::vector<std::uint32_t> seen(prim_count, 0);
  std::vector<std::uint32_t> stack{0};
  std::size_t visited = 0;
  while (!stack.empty()) {
    const std::uint32_t i = stack.back();
    stack.pop_back();
    if (i >= nodes.size()) return "node index " + std::to_string(i) + " out of range";
    if (++visited > nodes.size()) return "cycle or shared node in the tree";
    const Bvh2Node& n = nodes[i];
    if (n.is_leaf()) {
      if (std::size_t(n.index) + n.count > prim_ids.size())
        return "leaf " + std::to_string(i) + " range past prim_ids";
      for (std::uint32_t k = n.index; k < n.index + n.count; ++k) {
        const std::uint32_t p = prim_ids[k];
        if (p >= prim_count) return "prim id " + std::to_string(p) + " out of range";
        if (seen[p] == i + 1 || (seen[p] != 0 && references == References::unique))
          return "prim " + std::to_string(p) + " referenced twice";
        seen[p] = i + 1;  // the last leaf that referenced it
        if (!prim_boxes[p].empty() && !bounds_reference(n.box, prim_boxes[p], references))
          return "leaf " + std::to_string(i) + " box does not " +
                 (references == References::unique ? "contain" : "overlap") + " prim " +
                 std::to_string(p);
      }
      continue;
    }
    for (std::uint32_t c : {i + 1, n.index}) {
      if (c >= nodes.size() || c <= i) return "bad child index at node " + std::to_string(i);
      if (!n.box.contains(nodes[c].box))
        return "child " + std::to_string(c) + " box not inside parent " + std::to_string(i);
      stack.push_back(c);
    }
  }
  if (visited != nodes.size()) return "unreachable nodes";
  for (std::size_t p = 0; p < prim_count; ++p)
    if (!seen[p]) return "prim " + std::to_string(p) + " not referenced";
  return "";
}

}  // namespace hitscan
