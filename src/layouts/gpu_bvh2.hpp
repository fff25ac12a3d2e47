// The BVH2 flattened for a GPU (Aila and Laine 2009, "Understanding the Efficiency of Ray
// Traversal on GPUs"): every inner node holds both children's boxes, so that one 64-byte fetch
// decides which children a ray enters, and leaves are runs of precomputed triangles that the
// traversal reads in order. Built from any Bvh2 on the CPU, uploaded once (src/cuda/), and
// traversed by traversal/gpu_bvh2.hpp on the device and, in the tests, on the host.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "geometry/aabb.hpp"
#include "geometry/triangle.hpp"
#include "layouts/bvh2.hpp"

namespace hitscan {

/// A child reference: >= 0 an inner node's index, < 0 a leaf whose triangles start at
/// ~ref in GpuBvh2::tris; gpu_no_node (positive, above every index) is "none".
inline constexpr std::int32_t gpu_no_node = 0x7fffffff;

HITSCAN_INLINE bool gpu_is_inner(std::int32_t ref) {
  return static_cast<std::uint32_t>(ref) < static_cast<std::uint32_t>(gpu_no_node);
}
HITSCAN_INLINE bool gpu_is_leaf(std::int32_t ref) { return ref < 0; }

// 64 B: two child boxes (2 x 24), two child references (2 x 4), two leaf sizes (2 x 4, 0 for
// an inner child; read by validate() and the stats, the traversal stops at the end flag of
// the leaf's last triangle instead). Four 16-byte loads on the device.
struct alignas(16) GpuBvh2Node {
  Aabb box[2];
  std::int32_t child[2];
  std::uint32_t leaf_size[2];
};
static_assert(sizeof(GpuBvh2Node) == 64);

/// Top bit of GpuTriangle::id: the last triangle of its leaf.
inline constexpr std::uint32_t gpu_leaf_end = 0x80000000u;

// 48 B: the three vertices the watertight test reads (geometry/triangle.hpp: the same floats
// as every CPU kernel, so the same t, u, v bit for bit; NaN for degenerate triangles), the
// mesh's triangle id with the leaf-end flag, and padding to three 16-byte loads.
struct alignas(16) GpuTriangle {
  Vec3f p0;
  std::uint32_t id;  // triangle id | gpu_leaf_end on the last of a leaf
  Vec3f p1;
  float pad1;
  Vec3f p2;
  float pad2;
};
static_assert(sizeof(GpuTriangle) == 48);

struct GpuBvh2 {
  /// nodes[0] is the root. A tree whose root is a leaf gets one node whose first child is that
  /// leaf and whose second has an empty box (no ray enters it). Empty when the Bvh2 is.
  std::vector<GpuBvh2Node> nodes;
  /// In the Bvh2's leaf order (its prim_ids): a leaf's triangles are consecutive.
  std::vector<GpuTriangle> tris;
  Aabb bounds;  // the root's box

  /// Checks every child reference and leaf run: indices in range, each inner node referenced
  /// once, each leaf a run of leaf_size triangles of which only the last has the end flag,
  /// ids below prim_count. Returns "" when valid, else the first violation found.
  std::string validate(std::size_t prim_count) const;
};

/// Flattens a Bvh2 whose leaves index `tris` (by triangle id, as make_triangles gives them).
GpuBvh2 flatten_gpu_bvh2(const Bvh2& bvh, std::span<const Triangle> tris);

}  // namespace hitscan
