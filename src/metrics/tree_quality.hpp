// Quality measures of a built BVH2 beside the SAH cost (builders/cost_model.hpp: MacDonald and
// Booth 1990, in the form of Aila, Karras and Laine 2013): EPO (end-point overlap, Aila, Karras
// and Laine 2013) and the shape figures (depth, leaf sizes).
#pragma once

#include <cstddef>
#include <span>
#include <vector>

#include "builders/cost_model.hpp"
#include "geometry/triangle.hpp"
#include "hitscan/options.hpp"
#include "layouts/bvh2.hpp"
#include "layouts/bvhn.hpp"
#include "parallel/thread_pool.hpp"

namespace hitscan {

/// Expected nodes entered by a random line through the root box, with no early termination
/// (Cauchy-Crofton: P(enter n | enter root) = area(n) / area(root)), leaves included.
double expected_node_visits(const Bvh2& bvh);

/// Sum over nodes n of C_n * area(triangles not below n, clipped to box(n)) / total area, with
/// C_n = C_node for inner nodes and C_triangle * count for leaves; a triangle referenced from
/// several leaves counts once, below every node above any of them. leaf_tris[k] is the triangle
/// of bvh.prim_ids[k]; each subtree must own a contiguous range of prim_ids (all BVH2 builders
/// here guarantee it). `interrupt` (may be null) is checked every 1024 triangles.
double end_point_overlap(const Bvh2& bvh, std::span<const Triangle> leaf_tris,
                         const SahCosts& costs, ThreadPool& pool, unsigned threads,
                         Interrupt* interrupt = nullptr);

struct TreeShape {
  std::size_t max_depth = 0;
  double average_leaf_depth = 0;  // over leaves, the root at depth 1
  std::vector<std::size_t> leaf_size_histogram;  // [k] = number of leaves holding k primitives
};
TreeShape tree_shape(const Bvh2& bvh);

/// The same figures for an N-wide BVH: one wide node visit costs C_node (all its boxes are
/// tested at once); leaves are the slots holding triangles, entered with their slot's area.
struct WideQuality {
  double sah_cost = 0;
  double expected_node_visits = 0;       // wide nodes and leaves entered per ray
  double expected_triangle_tests = 0;    // real triangles (not padding lanes) per ray
  double block_fill = 0;                 // real triangles / Tri4 lanes
  TreeShape shape;
};
template <int N>
WideQuality wide_quality(const BvhN<N>& bvh, const SahCosts& costs);

/// Area of the part of a triangle inside a box (Sutherland-Hodgman clip against six planes).
double clipped_area(const Triangle& tri, const Aabb& box);

}  // namespace hitscan
