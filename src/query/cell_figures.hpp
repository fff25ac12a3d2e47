// Statistics of a space subdivision (kd-tree, octree), where a node's cell is not stored but
// follows from its parent's: shape, and the cost prediction of Aronov, Bronnimann, Chang and
// Chiang 2005, where a random line meeting the root cell meets a cell with probability
// S(cell) / S(root). The BVHs' counterpart is metrics/tree_quality.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "geometry/aabb.hpp"
#include "hitscan/accel.hpp"

namespace hitscan {

/// Walks the cells from the root (node 0, cell root_cell). expand(node, cell, visit) returns
/// the leaf's triangle count, or calls visit(child, child_cell) for each child of an inner
/// node and returns -1. Fills the shape and the predictions of s, and sah_cost with
/// s.traversal_cost and s.intersection_cost, which must be set.
template <typename Expand>
void fill_cell_stats(const Aabb& root_cell, Expand expand, AccelStats& s) {
  struct Visit {
    std::uint32_t node;
    Aabb cell;
    std::size_t depth;
  };
  const double root_area = root_cell.half_area();
  double inner_area = 0, node_area = 0, leaf_triangle_area = 0, leaf_depths = 0;
  std::size_t leaves = 0, depth = 0;
  std::vector<std::size_t> histogram;
  std::vector<Visit> stack{{0u, root_cell, 1u}};
  while (!stack.empty()) {
    const Visit v = stack.back();
    stack.pop_back();
    const double share = root_area > 0 ? double(v.cell.half_area()) / root_area : 0.0;
    node_area += share;
    depth = std::max(depth, v.depth);
    const auto visit = [&, d = v.depth + 1](std::uint32_t c, const Aabb& cell) {
      stack.push_back({c, cell, d});
    };
    const long count = expand(v.node, v.cell, visit);
    if (count < 0) {
      inner_area += share;
      continue;
    }
    ++leaves;
    leaf_depths += double(v.depth);
    leaf_triangle_area += share * double(count);
    if (histogram.size() <= std::size_t(count)) histogram.resize(std::size_t(count) + 1, 0);
    ++histogram[std::size_t(count)];
  }
  s.leaves = leaves;
  s.depth = depth;
  s.average_leaf_depth = leaves ? leaf_depths / double(leaves) : 0.0;
  s.leaf_size_histogram = histogram;
  s.predicted_nodes_per_ray = node_area;
  s.predicted_triangles_per_ray = leaf_triangle_area;
  s.sah_cost = s.traversal_cost * inner_area + s.intersection_cost * leaf_triangle_area;
}

}  // namespace hitscan
