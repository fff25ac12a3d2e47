// The kd-tree layout: 8-byte nodes, the two children of an inner node adjacent in memory,
// leaves indexing a list of triangle ids. A triangle is referenced by every leaf whose cell it
// meets, so prim_ids is usually longer than the triangle count.
#pragma once

#include <bit>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "geometry/aabb.hpp"
#include "geometry/triangle.hpp"

namespace hitscan {

/// 8 B. word: low 2 bits = split axis (0..2) or 3 for a leaf; high 30 bits = index of the left
/// child (the right one follows it) or, for a leaf, of its first entry in prim_ids. payload:
/// the split position's bits (inner) or the leaf's reference count.
struct KdNode {
  std::uint32_t payload = 0;
  std::uint32_t word = 3;

  static constexpr std::uint32_t max_index = (1u << 30) - 1;

  static KdNode inner(int axis, float split, std::uint32_t left_child) {
    return {std::bit_cast<std::uint32_t>(split), (left_child << 2) | std::uint32_t(axis)};
  }
  static KdNode leaf(std::uint32_t first, std::uint32_t count) {
    return {count, (first << 2) | 3u};
  }
  bool is_leaf() const { return (word & 3u) == 3u; }
  int axis() const { return int(word & 3u); }
  float split() const { return std::bit_cast<float>(payload); }
  std::uint32_t left_child() const { return word >> 2; }
  std::uint32_t first() const { return word >> 2; }
  std::uint32_t count() const { return payload; }
};
static_assert(sizeof(KdNode) == 8);

/// Deepest tree (root = depth 1) the kernel's fixed stack supports; the builder stays within.
inline constexpr std::size_t kdtree_max_depth = 64;

struct KdTree {
  std::vector<KdNode> nodes;            // nodes[0] is the root
  std::vector<std::uint32_t> prim_ids;  // leaf ranges index into this
  Aabb bounds;                          // the root cell: the non-degenerate triangles' box

  std::size_t leaf_count() const;
  std::size_t depth() const;
  /// Checks the invariants of the builder for the mesh's triangles (degenerate ones with NaN
  /// vertices): well-formed indices (children after their parent, every node reached once),
  /// split positions inside their cell (so every leaf cell lies in the root box), the root box
  /// around every non-degenerate triangle, each of those referenced by at least one leaf, no
  /// triangle twice in one leaf, and every reference's triangle box meeting its leaf's cell.
  /// Returns "" when valid, else the first violation found.
  std::string validate(std::span<const Triangle> tris) const;
};

/// The box of a triangle as the kd-tree sees it (empty for a degenerate one).
Aabb kd_triangle_box(const Triangle& tri);

}  // namespace hitscan
