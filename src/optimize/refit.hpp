// Refitting a tree to moved vertices (Wald, Boulos and Shirley 2007): the topology stays, every
// box is recomputed bottom up from the triangles its leaves hold, and the leaves' copies of
// the triangles are rewritten. The tree stays exact (each box bounds what lies under it); its
// quality falls as triangles that share a leaf move apart, which the SAH cost measures.
#pragma once

#include <span>

#include "geometry/triangle.hpp"
#include "hitscan/mesh.hpp"
#include "layouts/bvh2.hpp"
#include "layouts/bvhn.hpp"
#include "parallel/thread_pool.hpp"

namespace hitscan {

/// Leaf boxes from the mesh's vertices, in parallel; then the inner nodes in one backward pass
/// (a child follows its parent in the array). A spatial-split tree's leaves then bound whole
/// triangles, not their clipped parts: still exact, looser.
void refit(Bvh2& bvh, const Mesh& mesh, ThreadPool& pool, unsigned threads);
/// The same over any primitives, prim_boxes[id] bounding primitive id (the instances of a
/// top-level tree).
void refit(Bvh2& bvh, std::span<const Aabb> prim_boxes, ThreadPool& pool, unsigned threads);

/// The same for a wide tree: its Tri4 blocks rewritten from tris (make_triangles(mesh)), the
/// leaf slots' boxes from the mesh's vertices, then the inner slots and the root box.
template <int N>
void refit(BvhN<N>& bvh, const Mesh& mesh, std::span<const Triangle> tris, ThreadPool& pool,
           unsigned threads);

extern template void refit<4>(BvhN<4>&, const Mesh&, std::span<const Triangle>, ThreadPool&,
                              unsigned);
extern template void refit<8>(BvhN<8>&, const Mesh&, std::span<const Triangle>, ThreadPool&,
                              unsigned);

}  // namespace hitscan
