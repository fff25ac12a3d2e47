// Binary BVH -> N-wide BVH by the SAH-optimal collapse (Ylitie, Karras and Laine 2017): a
// dynamic programme over the binary tree, bottom up, finds for every subtree the cheapest
// way to fill 1..N slots of its parent (as one leaf, as one wide node, or split between its
// two children), with the wide SAH's costs: a wide node visit tests all its boxes at once,
// and a leaf costs one test per Tri4 block, however many of its four lanes hold triangles.
// Binary leaves become runs of Tri4 blocks; a subtree of up to 4 (and max_leaf_size)
// triangles may become one leaf, filling one block.
#pragma once

#include <span>

#include "geometry/triangle.hpp"
#include "layouts/bvh2.hpp"
#include "layouts/bvhn.hpp"

namespace hitscan {

/// The wide SAH's costs the collapse minimises, in units of one wide node visit (N box tests
/// at once): a Tri4 block (four watertight tests at once) takes about as many instructions.
inline constexpr float wide_node_cost = 1.0f;
inline constexpr float wide_block_cost = 1.0f;

/// tris are the mesh's triangles in mesh order (bvh.prim_ids index into them).
template <int N>
BvhN<N> collapse_to_wide(const Bvh2& bvh, std::span<const Triangle> tris,
                         std::uint32_t max_leaf_size);

}  // namespace hitscan
