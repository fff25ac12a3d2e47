// The stored trees flattened into boxes, for Accel::node_boxes(): one NodeBox per node, depth
// first. BVHs give each node's bounding box; kd-trees and octrees store no boxes, so each
// cell is derived from the root cell and the split planes (octants) on the way down, with
// the same expressions as their builders and kernels.
#pragma once

#include <vector>

#include "hitscan/accel.hpp"
#include "layouts/bvh2.hpp"
#include "layouts/bvhn.hpp"
#include "layouts/kdtree.hpp"
#include "layouts/octree.hpp"

namespace hitscan {

/// Every node in array order (the layout is depth first); a leaf's primitives = its count.
std::vector<NodeBox> node_boxes(const Bvh2& bvh);
/// A wide node, then its used slots in slot order: an inner slot is the wide node it points
/// to (depth + 1, its box the slot's box), a leaf slot a leaf (depth + 1) counting the
/// non-padding lanes of its Tri4 blocks. The root wide node's box is the union of its slots.
template <int N>
std::vector<NodeBox> node_boxes(const BvhN<N>& bvh);
/// Cells from KdTree::bounds and the split planes; left child first.
std::vector<NodeBox> node_boxes(const KdTree& tree);
/// Cells from Octree::root and octree_child_box; the stored (non-empty) children only, in
/// child order.
std::vector<NodeBox> node_boxes(const Octree& tree);

}  // namespace hitscan
