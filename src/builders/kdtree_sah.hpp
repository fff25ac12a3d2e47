// SAH kd-tree builder in O(N log N) (Wald and Havran 2006, "On building fast kd-trees for ray
// tracing, and on doing that in O(N log N)"): perfect splits at the faces of each triangle's
// box clipped to the node's cell, one sort of the events at the root, kept sorted while
// partitioning; automatic termination by the SAH.
#pragma once

#include <cstddef>
#include <span>

#include "geometry/triangle.hpp"
#include "hitscan/options.hpp"
#include "layouts/kdtree.hpp"

namespace hitscan {

/// The kd-tree's own cost model (the paper's constants), apart from BuildOptions' generic SAH
/// constants, which only the statistics use.
struct KdTreeSahConfig {
  float traversal_cost = 15.0f;    // K_T: one inner node step
  float intersection_cost = 20.0f; // K_I: one ray/triangle test
  float empty_bonus = 0.8f;        // lambda: cost multiplier of a split with an empty side
  /// Cells with at most this many triangles become leaves without a search.
  std::size_t min_leaf_size = 1;
  /// Cells with more triangles are split even where the cost model prefers a leaf, if the
  /// best plane leaves each side with fewer (0 = never forced: the cost model alone decides).
  std::size_t max_leaf_size = 0;
  /// Deepest tree (root = depth 1); 0 = 8 + 1.3 log2(N). Always capped at kdtree_max_depth.
  std::size_t max_depth = 0;
  /// Most nodes and triangle references: the layout's 30-bit indices (smaller in tests, to
  /// reach the check that a mesh past them fails with an Error rather than a corrupt tree).
  std::size_t max_indices = KdNode::max_index;
  /// Lets the caller stop the build (hitscan/options.hpp); null: never stops.
  Interrupt* interrupt = nullptr;
};

/// tris are the mesh's triangles (degenerate ones, with NaN vertices, are left out of the
/// cells: they are never hit), boxes their boxes (triangle_boxes: degenerate ones too, so
/// that the root cell is the mesh's box). Sequential and deterministic.
KdTree build_kdtree_sah(std::span<const Triangle> tris, std::span<const Aabb> boxes,
                        const KdTreeSahConfig& config = {});

}  // namespace hitscan
