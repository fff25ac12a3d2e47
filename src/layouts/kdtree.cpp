#include "layouts/kdtree.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

#include "layouts/tree_shape.hpp"

namespace hitscan {

Aabb kd_triangle_box(const Triangle& tri) {
  Aabb box;
  if (std::isnan(tri.p0.x)) return box;  // degenerate: never hit, never referenced
  box.extend(tri.p0), box.extend(tri.p1), box.extend(tri.p2);
  return box;
}

std::size_t KdTree::leaf_count() const { return count_leaves(nodes); }

std::size_t KdTree::depth() const {
  return tree_depth(nodes, [](std::uint32_t, const KdNode& n, auto visit) {
    visit(n.left_child()), visit(n.left_child() + 1);
  });
}

std::string KdTree::validate(std::span<const Triangle> tris) const {
  if (nodes.empty()) return "no nodes";
  std::vector<Aabb> boxes(tris.size());
  for (std::size_t p = 0; p < tris.size(); ++p) {
    boxes[p] = kd_triangle_box(tris[p]);
    if (!boxes[p].empty() && !bounds.contains(boxes[p]))
      return "root box does not contain triangle " + std::to_string(p);
  }
  std::vector<std::uint32_t> seen(tris.size(), 0);  // 1 + the last leaf referencing it
  std::vector<std::pair<std::uint32_t, Aabb>> stack{{0u, bounds}};
  std::size_t visited = 0;
  while (!stack.empty()) {
    const auto [i, cell] = stack.back();
    stack.pop_back();
    if (i >= nodes.size()) return "node index " + std::to_string(i) + " out of range";
    if (++visited > nodes.size()) return "cycle or shared node in the tree";
    const KdNode& n = nodes[i];
    if (n.is_leaf()) {
      if (std::size_t(n.first()) + n.count() > prim_ids.size())
        return "leaf " + std::to_string(i) + " range past prim_ids";
      for (std::uint32_t k = n.first(); k < n.first() + n.count(); ++k) {
        const std::uint32_t p = prim_ids[k];
        if (p >= tris.size()) return "prim id " + std::to_string(p) + " out of range";
        if (seen[p] == i + 1)
          return "prim " + std::to_string(p) + " twice in leaf " + std::to_string(i);
        seen[p] = i + 1;
        if (boxes[p].empty()) return "degenerate prim " + std::to_string(p) + " referenced";
        if (!boxes[p].overlaps(cell))
          return "prim " + std::to_string(p) + " outside the cell of leaf " + std::to_string(i);
      }
      continue;
    }
    const std::uint32_t c = n.left_child();
    if (std::size_t(c) + 1 >= nodes.size() || c <= i)
      return "bad child index at node " + std::to_string(i);
    const float pos = n.split();
    if (!(pos >= cell.lo[n.axis()] && pos <= cell.hi[n.axis()]))
      return "split of node " + std::to_string(i) + " outside its cell";
    Aabb left, right;
    split_cell(cell, n.axis(), pos, left, right);
    stack.push_back({c, left});
    stack.push_back({c + 1, right});
  }
  if (visited != nodes.size()) return "unreachable nodes";
  for (std::size_t p = 0; p < tris.size(); ++p)
    if (!boxes[p].empty() && !seen[p]) return "prim " + std::to_string(p) + " not referenced";
  return "";
}

}  // namespace hitscan
