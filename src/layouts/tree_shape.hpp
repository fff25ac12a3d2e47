// Leaf count and depth of a tree stored as a node array with the root at 0, shared by the
// binary BVH, kd-tree and octree layouts; each says how to reach an inner node's children.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <utility>
#include <vector>

namespace hitscan {

template <typename Node>
std::size_t count_leaves(const std::vector<Node>& nodes) {
  return static_cast<std::size_t>(
      std::count_if(nodes.begin(), nodes.end(), [](const Node& n) { return n.is_leaf(); }));
}

/// Deepest node, the root at depth 1 (0 for no nodes). for_each_child(index, node, visit)
/// calls visit(child index) for each child of the inner node at index.
template <typename Node, typename ForEachChild>
std::size_t tree_depth(const std::vector<Node>& nodes, ForEachChild for_each_child) {
  if (nodes.empty()) return 0;
  std::size_t deepest = 0;
  std::vector<std::pair<std::uint32_t, std::size_t>> stack{{0u, 1u}};
  while (!stack.empty()) {
    const auto [i, d] = stack.back();
    stack.pop_back();
    deepest = std::max(deepest, d);
    if (nodes[i].is_leaf()) continue;
    for_each_child(i, nodes[i], [&, d = d](std::uint32_t c) { stack.push_back({c, d + 1}); });
  }
  return deepest;
}

}  // namespace hitscan
