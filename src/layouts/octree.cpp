#include "layouts/octree.hpp"

#include <algorithm>
#include <cmath>

#include "geometry/triangle_box.hpp"
#include "layouts/tree_shape.hpp"

namespace hitscan {

namespace {

struct Visit {
  std::uint32_t node;
  Aabb cell;
  std::size_t depth;
};

}  // namespace

std::size_t Octree::leaf_count() const { return count_leaves(nodes); }

std::size_t Octree::depth() const {
  return tree_depth(nodes, [](std::uint32_t, const OctreeNode& n, auto visit) {
    for (int c = 0; c < 8; ++c)
      if (n.mask() >> c & 1) visit(n.child(c));
  });
}

std::string Octree::validate(std::span<const Triangle> tris) const {
  if (nodes.empty()) return "no nodes";
  if (root.empty()) return "empty root cell";
  if (!(pad >= 0.0f)) return "negative or NaN pad";
  std::vector<std::uint32_t> seen(tris.size(), 0);  // last leaf (node + 1) referencing it
  std::vector<Visit> stack{{0u, root, 1u}};
  std::size_t visited = 0;
  while (!stack.empty()) {
    const Visit v = stack.back();
    stack.pop_back();
    if (++visited > nodes.size()) return "cycle or shared node in the tree";
    if (v.depth > octree_max_depth) return "deeper than octree_max_depth";
    const OctreeNode& n = nodes[v.node];
    const std::string at = " at node " + std::to_string(v.node);
    if (n.is_leaf()) {
      if (std::size_t(n.index) + n.count() > prim_ids.size()) return "leaf range past prim_ids" + at;
      if (n.count() == 0 && v.node != 0) return "empty leaf stored" + at;
      const Aabb box = reference_box(v.cell);
      for (std::uint32_t k = n.index; k < n.index + n.count(); ++k) {
        const std::uint32_t p = prim_ids[k];
        if (p >= tris.size()) return "prim id " + std::to_string(p) + " out of range" + at;
        if (std::isnan(tris[p].p0.x)) return "degenerate prim " + std::to_string(p) + " stored" + at;
        if (seen[p] == v.node + 1) return "prim " + std::to_string(p) + " twice in a leaf" + at;
        seen[p] = v.node + 1;
        if (!triangle_overlaps_box(tris[p], box))
          return "prim " + std::to_string(p) + " does not overlap its leaf's cell" + at;
      }
      continue;
    }
    if ((n.info & ~0xffu) != 0 || n.mask() == 0) return "bad child mask" + at;
    const std::uint32_t last = n.index + std::uint32_t(std::popcount(n.mask())) - 1;
    if (n.index <= v.node || last >= nodes.size() || last < n.index)
      return "bad first child index" + at;
    for (int c = 0; c < 8; ++c)
      if (n.mask() >> c & 1) stack.push_back({n.child(c), octree_child_box(v.cell, c), v.depth + 1});
  }
  if (visited != nodes.size()) return "unreachable nodes";
  for (std::size_t p = 0; p < tris.size(); ++p)
    if (!seen[p] && !std::isnan(tris[p].p0.x)) return "prim " + std::to_string(p) + " not referenced";
  return "";
}

}  // namespace hitscan
