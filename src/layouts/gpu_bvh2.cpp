// Bvh2 -> GpuBvh2: one pass over the depth-first nodes numbers the inner nodes, a second writes
// each inner node's two children (boxes and references) and the leaves' triangle runs.
#include "layouts/gpu_bvh2.hpp"

#include <limits>

namespace hitscan {

namespace {

GpuTriangle gpu_triangle(const Triangle& t, std::uint32_t id, bool last) {
  return {t.p0, id | (last ? gpu_leaf_end : 0u), t.p1, 0.0f, t.p2, 0.0f};
}

}  // namespace

GpuBvh2 flatten_gpu_bvh2(const Bvh2& bvh, std::span<const Triangle> tris) {
  GpuBvh2 out;
  if (bvh.nodes.empty()) return out;
  out.bounds = bvh.nodes[0].box;
  out.tris.resize(bvh.prim_ids.size());
  for (const Bvh2Node& n : bvh.nodes) {
    if (!n.is_leaf()) continue;
    for (std::uint32_t k = n.index; k < n.index + n.count; ++k)
      out.tris[k] = gpu_triangle(tris[bvh.prim_ids[k]], bvh.prim_ids[k], k + 1 == n.index + n.count);
  }
  const auto leaf_ref = [](const Bvh2Node& n) { return ~static_cast<std::int32_t>(n.index); };
  if (bvh.nodes[0].is_leaf()) {
    GpuBvh2Node root;
    root.box[0] = bvh.nodes[0].box;  // box[1] stays empty: lo = +inf > hi = -inf
    root.child[0] = root.child[1] = leaf_ref(bvh.nodes[0]);
    root.leaf_size[0] = bvh.nodes[0].count;
    root.leaf_size[1] = 0;
    out.nodes.push_back(root);
    return out;
  }
  // Inner nodes keep their depth-first order, so the root stays at 0.
  std::vector<std::int32_t> index(bvh.nodes.size(), gpu_no_node);
  std::int32_t inner = 0;
  for (std::size_t i = 0; i < bvh.nodes.size(); ++i)
    if (!bvh.nodes[i].is_leaf()) index[i] = inner++;
  out.nodes.resize(static_cast<std::size_t>(inner));
  for (std::size_t i = 0; i < bvh.nodes.size(); ++i) {
    if (bvh.nodes[i].is_leaf()) continue;
    GpuBvh2Node& g = out.nodes[static_cast<std::size_t>(index[i])];
    const std::size_t children[2] = {i + 1, bvh.nodes[i].index};
    for (int c = 0; c < 2; ++c) {
      const Bvh2Node& child = bvh.nodes[children[c]];
      g.box[c] = child.box;
      g.child[c] = child.is_leaf() ? leaf_ref(child) : index[children[c]];
      g.leaf_size[c] = child.is_leaf() ? child.count : 0;
    }
  }
  return out;
}

std::string GpuBvh2::validate(std::size_t prim_count) const {
  if (nodes.empty()) return tris.empty() ? "" : "triangles without nodes";
  std::vector<std::uint8_t> referenced(nodes.size(), 0), covered(tris.size(), 0);
  referenced[0] = 1;  // the root
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    const GpuBvh2Node& n = nodes[i];
    for (int c = 0; c < 2; ++c) {
      const std::string where = "node " + std::to_string(i) + " child " + std::to_string(c);
      const std::int32_t ref = n.child[c];
      if (gpu_is_inner(ref)) {
        if (n.leaf_size[c] != 0) return where + ": inner child with a leaf size";
        if (static_cast<std::size_t>(ref) >= nodes.size()) return where + ": node index out of range";
        if (static_cast<std::size_t>(ref) <= i) return where + ": child before its parent";
        if (referenced[static_cast<std::size_t>(ref)]++) return where + ": node referenced twice";
        continue;
      }
      if (!gpu_is_leaf(ref)) return where + ": no child";
      if (c == 1 && n.child[1] == n.child[0] && n.box[1].empty()) continue;  // a leaf root
      const std::size_t first = static_cast<std::size_t>(~ref), size = n.leaf_size[c];
      if (size == 0 || first + size > tris.size()) return where + ": leaf run out of range";
      for (std::size_t k = first; k < first + size; ++k) {
        if (covered[k]++) return where + ": triangle " + std::to_string(k) + " in two leaves";
        const bool last = (tris[k].id & gpu_leaf_end) != 0;
        if (last != (k + 1 == first + size)) return where + ": leaf end flag misplaced at " + std::to_string(k);
        if ((tris[k].id & ~gpu_leaf_end) >= prim_count) return where + ": triangle id out of range";
      }
    }
  }
  for (std::size_t i = 0; i < nodes.size(); ++i)
    if (!referenced[i]) return "node " + std::to_string(i) + " is unreachable";
  for (std::size_t k = 0; k < tris.size(); ++k)
    if (!covered[k]) return "triangle slot " + std::to_string(k) + " is in no leaf";
  return "";
}

}  // namespace hitscan
