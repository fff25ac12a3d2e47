// Accel::node_boxes() for each tree layout, and the refusal of structures that store none.
#include "query/node_boxes.hpp"

#include <cstdint>
#include <string>
#include <utility>

#include "hitscan/error.hpp"
#include "query/structure.hpp"

namespace hitscan {

namespace {

NodeBox make_box(const Aabb& box, std::uint32_t depth, bool leaf, std::uint32_t primitives) {
  NodeBox out;
  for (int a = 0; a < 3; ++a) out.lower[a] = box.lo[a], out.upper[a] = box.hi[a];
  out.depth = depth;
  out.leaf = leaf;
  out.primitives = leaf ? primitives : 0;
  return out;
}

/// A node still to list: its index, depth and box (a wide slot's box, or a subdivision's
/// cell, is known only from the parent). Wide leaves have no node of their own: they carry
/// their triangle count instead.
struct Pending {
  std::uint32_t node = 0;
  std::uint32_t depth = 0;
  Aabb box;
  bool leaf = false;
  std::uint32_t primitives = 0;
};

}  // namespace

std::vector<NodeBox> Structure::node_boxes(const std::string& name) const {
  throw Error(ErrorCode::unsupported,
              "node_boxes(): structure '" + name +
                  "' stores no tree; expected a structure with one (a BVH, kd-tree or octree)");
}

std::vector<NodeBox> node_boxes(const Bvh2& bvh) {
  std::vector<NodeBox> out;
  out.reserve(bvh.nodes.size());
  // The first child is pushed last, so the output follows the (depth-first) array order.
  std::vector<std::pair<std::uint32_t, std::uint32_t>> stack;  // (node, depth)
  if (!bvh.nodes.empty()) stack.push_back({0u, 0u});
  while (!stack.empty()) {
    const auto [i, depth] = stack.back();
    stack.pop_back();
    const Bvh2Node& n = bvh.nodes[i];
    out.push_back(make_box(n.box, depth, n.is_leaf(), n.count));
    if (n.is_leaf()) continue;
    stack.push_back({n.index, depth + 1});
    stack.push_back({i + 1, depth + 1});
  }
  return out;
}

template <int N>
std::vector<NodeBox> node_boxes(const BvhN<N>& bvh) {
  std::vector<NodeBox> out;
  if (bvh.nodes.empty()) return out;
  Pending root;
  for (int k = 0; k < N; ++k)
    if (bvh.nodes[0].used(k)) root.box.extend(bvh.nodes[0].box(k));
  std::vector<Pending> stack{root};
  while (!stack.empty()) {
    const Pending p = stack.back();
    stack.pop_back();
    out.push_back(make_box(p.box, p.depth, p.leaf, p.primitives));
    if (p.leaf) continue;
    const WideNode<N>& n = bvh.nodes[p.node];
    for (int k = N; k-- > 0;) {  // reversed, so that slot 0 is listed first
      if (!n.used(k)) continue;
      Pending child{n.child[k], p.depth + 1, n.box(k), n.blocks[k] > 0, 0};
      for (std::uint32_t b = n.child[k]; child.leaf && b < n.child[k] + n.blocks[k]; ++b)
        for (int lane = 0; lane < 4; ++lane)
          child.primitives += bvh.blocks[b].id[lane] != wide_padding_id;
      stack.push_back(child);
    }
  }
  return out;
}

template std::vector<NodeBox> node_boxes(const BvhN<4>&);
template std::vector<NodeBox> node_boxes(const BvhN<8>&);

std::vector<NodeBox> node_boxes(const KdTree& tree) {
  std::vector<NodeBox> out;
  out.reserve(tree.nodes.size());
  if (tree.nodes.empty()) return out;
  std::vector<Pending> stack{{0u, 0u, tree.bounds}};
  while (!stack.empty()) {
    const Pending p = stack.back();
    stack.pop_back();
    const KdNode& n = tree.nodes[p.node];
    out.push_back(make_box(p.box, p.depth, n.is_leaf(), n.count()));
    if (n.is_leaf()) continue;
    Pending left{n.left_child(), p.depth + 1, {}}, right{n.left_child() + 1, p.depth + 1, {}};
    split_cell(p.box, n.axis(), n.split(), left.box, right.box);
    stack.push_back(right);
    stack.push_back(left);
  }
  return out;
}

std::vector<NodeBox> node_boxes(const Octree& tree) {
  std::vector<NodeBox> out;
  out.reserve(tree.nodes.size());
  if (tree.nodes.empty()) return out;
  std::vector<Pending> stack{{0u, 0u, tree.root}};
  while (!stack.empty()) {
    const Pending p = stack.back();
    stack.pop_back();
    const OctreeNode& n = tree.nodes[p.node];
    out.push_back(make_box(p.box, p.depth, n.is_leaf(), n.count()));
    if (n.is_leaf()) continue;
    for (int c = 8; c-- > 0;)  // reversed, so that child 0 is listed first
      if (n.mask() >> c & 1)
        stack.push_back({n.child(c), p.depth + 1, octree_child_box(p.box, c)});
  }
  return out;
}

}  // namespace hitscan
