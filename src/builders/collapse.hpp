// Binary BVH -> N-wide BVH. Each wide node starts from a binary inner node's two children and
// repeatedly opens (replaces by its two children) the inner child with the largest surface
// area until it has N children or only leaves: a ray enters a child with probability
// proportional to its area, so opening the largest one removes the most expected node visits
// (the SAH cost of the wide tree) per slot spent. Binary leaves become runs of Tri4 blocks,
// and so do subtrees of up to 4 (and max_leaf_size) triangles, which fill one block.
#pragma once

#include <span>

#include "geometry/triangle.hpp"
#include "layouts/bvh2.hpp"
#include "layouts/bvhn.hpp"

namespace hitscan {

/// tris are the mesh's triangles in mesh order (bvh.prim_ids index into them).
template <int N>
BvhN<N> collapse_to_wide(const Bvh2& bvh, std::span<const Triangle> tris,
                         std::uint32_t max_leaf_size);

}  // namespace hitscan
