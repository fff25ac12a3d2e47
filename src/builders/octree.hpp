// Octree builder: the root cube is cut into 8 equal children, recursively, while a cell holds
// more than max_leaf_size triangles; a triangle is referenced by every child it overlaps,
// decided by the exact separating-axis test (geometry/triangle_box.hpp), not by its box.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

#include "geometry/triangle.hpp"
#include "hitscan/options.hpp"
#include "layouts/octree.hpp"

namespace hitscan {

struct OctreeConfig {
  /// Cells holding at most this many triangles become leaves (>= 1).
  std::uint32_t max_leaf_size = 4;
  /// Deepest level (root = 1), at most octree_max_depth.
  std::uint32_t max_depth = octree_max_depth;
  /// Costs of a cell visit and of a triangle test, for the stopping rule below.
  float traversal_cost = 1.0f, intersection_cost = 1.0f;
  /// A box the root must cover too: the mesh's bounds, which include the vertices of the
  /// dropped degenerate triangles, so that every ray meeting the mesh's box enters the root.
  Aabb cover;
  /// Most nodes and triangle references: the layout's 32-bit indices (smaller in tests, to
  /// reach the check that a mesh past them fails with an Error rather than a corrupt tree).
  std::size_t max_indices = 0xffffffffu;
  /// Optional: checked at the cells of at least interrupt_node_size triangles.
  Interrupt* interrupt = nullptr;
};

/// tris: make_triangles(mesh), in mesh order (prim_ids index them). Degenerate triangles (NaN
/// vertices) are dropped. Single-threaded and deterministic.
///
/// Root: the mesh's bounding box made a cube (its longest side, centred on the box), grown by
/// 1/256 of that side so that no triangle touches the root's faces. A cell is not cut when
/// cutting would not reduce its count (some child keeps every triangle while others copy
/// some: triangles meeting at one vertex, coincident triangles), nor when cutting would not
/// save a quarter of the expected work of a line through the cell (each child is met with
/// probability 1/4: (traversal_cost * k + intersection_cost * total) / 4 against
/// intersection_cost * n; overlapping triangles larger than the cell), nor when its side is
/// below 8 pads (float resolution), nor at max_depth.
Octree build_octree(std::span<const Triangle> tris, const OctreeConfig& config);

}  // namespace hitscan
