// Shared by the top-down BVH2 builders whose subtree sizes are not known in advance (SAH):
// nodes are allocated in pairs from an arena by any thread, in whatever order the parallel
// recursion produces, then laid out depth-first into a Bvh2 in one O(N) pass.
#pragma once

#include <atomic>
#include <bit>
#include <cstdint>
#include <span>
#include <vector>

#include "builders/prim_ref.hpp"
#include "layouts/bvh2.hpp"

namespace hitscan {

struct BuildNode {
  Aabb box;
  std::uint32_t first = 0;   // leaf: first ref; inner: index of the left child (right = +1)
  std::uint32_t count = 0;   // > 0 for a leaf
  std::uint8_t axis = 0;
};

/// Depth of the tree a median split builds over n primitives (leaves of one): the most a
/// subtree can add once a builder falls back to median splits to stay within bvh2_max_depth.
inline std::size_t median_depth(std::size_t n) {
  // The least d with 2^(d - 1) >= n, without a loop (asked at every node: its exit branch
  // was among a build's most mispredicted).
  return n <= 1 ? 1 : 1 + std::size_t(std::bit_width(n - 1));
}

class NodeArena {
 public:
  /// A binary tree over n >= 1 primitives has at most 2n - 1 nodes.
  explicit NodeArena(std::size_t prim_count) : nodes_(2 * prim_count - 1) {}
  std::uint32_t allocate_pair() { return next_.fetch_add(2); }
  /// Nodes allocated so far (the root included).
  std::uint32_t size() const { return next_.load(); }
  BuildNode& operator[](std::uint32_t i) { return nodes_[i]; }
  const std::vector<BuildNode>& nodes() const { return nodes_; }

 private:
  std::vector<BuildNode> nodes_;
  std::atomic<std::uint32_t> next_{1};  // 0 is the root
};

/// Depth-first Bvh2 from the arena (root at 0). The leaves' refs are gathered in depth-first
/// order, so each subtree owns a contiguous range of prim_ids even where the builder left gaps
/// between its ranges (spatial splits reserve room for the references they add).
inline Bvh2 to_depth_first(const NodeArena& arena, std::span<const PrimRef> refs) {
  Bvh2 bvh;
  bvh.nodes.reserve(arena.size());
  bvh.prim_ids.reserve(refs.size());
  const auto& in = arena.nodes();
  // (arena index, output index of the parent whose right child this is, or none)
  constexpr std::uint32_t none = ~0u;
  std::vector<std::pair<std::uint32_t, std::uint32_t>> stack{{0u, none}};
  while (!stack.empty()) {
    const auto [from, patch] = stack.back();
    stack.pop_back();
    const auto out = static_cast<std::uint32_t>(bvh.nodes.size());
    if (patch != none) bvh.nodes[patch].index = out;
    const BuildNode& b = in[from];
    Bvh2Node n;
    n.box = b.box;
    n.axis = b.axis;
    if (b.count > 0) {
      n.index = static_cast<std::uint32_t>(bvh.prim_ids.size());
      n.count = static_cast<std::uint16_t>(b.count);
      for (std::uint32_t k = b.first; k < b.first + b.count; ++k)
        bvh.prim_ids.push_back(refs[k].id);
    } else {
      stack.push_back({b.first + 1, out});  // right: popped after the whole left subtree
      stack.push_back({b.first, none});     // left: next, so it lands at out + 1
    }
    bvh.nodes.push_back(n);
  }
  return bvh;
}

}  // namespace hitscan
