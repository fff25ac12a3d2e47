#include "query/kdtree_structure.hpp"

#include <algorithm>
#include <limits>
#include <utility>
#include <vector>

#include "builders/kdtree_sah.hpp"
#include "builders/prim_ref.hpp"
#include "query/node_boxes.hpp"
#include "traversal/kdtree.hpp"

namespace hitscan {

namespace {

/// Shape and the cost prediction of Aronov, Bronnimann, Chang and Chiang 2005 for a space
/// subdivision: a ray through the root cell enters a cell with probability S(cell) / S(root).
struct KdFigures {
  std::size_t depth = 0;
  double average_leaf_depth = 0;
  std::vector<std::size_t> leaf_size_histogram;
  double inner_area = 0, node_area = 0, leaf_triangle_area = 0;  // relative to the root's
};

KdFigures kd_figures(const KdTree& tree) {
  KdFigures f;
  const double root_area = tree.bounds.half_area();
  struct Item {
    std::uint32_t node;
    std::size_t depth;
    Aabb cell;
  };
  std::vector<Item> stack{{0u, 1u, tree.bounds}};
  std::size_t leaves = 0, depth_sum = 0;
  while (!stack.empty()) {
    const Item it = stack.back();
    stack.pop_back();
    const KdNode& n = tree.nodes[it.node];
    const double share = root_area > 0 ? double(it.cell.half_area()) / root_area : 0.0;
    f.node_area += share;
    f.depth = std::max(f.depth, it.depth);
    if (n.is_leaf()) {
      ++leaves, depth_sum += it.depth;
      if (f.leaf_size_histogram.size() <= n.count()) f.leaf_size_histogram.resize(n.count() + 1);
      ++f.leaf_size_histogram[n.count()];
      f.leaf_triangle_area += share * double(n.count());
      continue;
    }
    f.inner_area += share;
    Aabb left, right;
    split_cell(it.cell, n.axis(), n.split(), left, right);
    stack.push_back({n.left_child() + 1, it.depth + 1, right});
    stack.push_back({n.left_child(), it.depth + 1, left});
  }
  f.average_leaf_depth = leaves ? double(depth_sum) / double(leaves) : 0.0;
  return f;
}

/// This thread's mailbox marks (one per triangle) and a fresh stamp for the next ray. Stamps
/// only grow, so marks left by any earlier ray, of any kd-tree, never match; on wrap-around
/// every mark is cleared.
KdMailbox next_mailbox(std::size_t triangles) {
  thread_local std::vector<std::uint32_t> marks;
  thread_local std::uint32_t stamp = 0;
  if (marks.size() < triangles) marks.resize(triangles, 0);
  if (++stamp == 0) {
    std::fill(marks.begin(), marks.end(), 0u);
    stamp = 1;
  }
  return {marks.data(), stamp};
}

class KdTreeStructure final : public RayByRayStructure<KdTreeStructure> {
 public:
  explicit KdTreeStructure(const Mesh& mesh, const BuildOptions& options)
      : triangles_(mesh.triangle_count()) {
    // Built sequentially whatever options.threads says: the same tree for any thread count.
    const std::vector<Triangle> tris = make_triangles(mesh);
    KdTreeSahConfig config;
    config.interrupt = options.interrupt;
    tree_ = build_kdtree_sah(tris, triangle_boxes(mesh), config);
    HITSCAN_ASSERT(tree_.depth() <= kdtree_max_depth);
    leaf_tris_.resize(tree_.prim_ids.size());
    for (std::size_t k = 0; k < leaf_tris_.size(); ++k) leaf_tris_[k] = tris[tree_.prim_ids[k]];
  }

  template <typename Policy, typename Counters>
  void trace(RayQuery& q, Counters& counters) const {
    trace_kdtree<Policy>(tree_, leaf_tris_, next_mailbox(triangles_), q, counters);
  }

  void fill_stats(AccelStats& s) const override {
    const KdFigures f = kd_figures(tree_);
    s.nodes = tree_.nodes.size();
    s.leaves = tree_.leaf_count();
    s.depth = f.depth;
    HITSCAN_ASSERT(s.depth <= kdtree_max_depth);
    s.average_leaf_depth = f.average_leaf_depth;
    s.leaf_size_histogram = f.leaf_size_histogram;
    s.memory_bytes = tree_.nodes.size() * sizeof(KdNode) +
                     tree_.prim_ids.size() * sizeof(std::uint32_t) +
                     leaf_tris_.size() * sizeof(Triangle);
    s.epo = std::numeric_limits<double>::quiet_NaN();  // defined for BVHs only
    s.predicted_nodes_per_ray = f.node_area;
    s.predicted_triangles_per_ray = f.leaf_triangle_area;
    // Reported with the constants the tree was built with (Wald and Havran's K_T = 15,
    // K_I = 20, in units of one triangle test), not BuildOptions' generic ones: these are
    // the costs the build minimised, and stats() names them.
    const KdTreeSahConfig built;
    s.traversal_cost = double(built.traversal_cost) / double(built.intersection_cost);
    s.intersection_cost = 1.0;
    s.sah_cost = s.traversal_cost * f.inner_area + s.intersection_cost * f.leaf_triangle_area;
    s.extra["references_per_triangle"] = double(tree_.prim_ids.size()) / double(triangles_);
    s.extra["empty_leaves"] =
        f.leaf_size_histogram.empty() ? 0.0 : double(f.leaf_size_histogram[0]);
  }

  std::vector<NodeBox> node_boxes(const std::string&) const override {
    return hitscan::node_boxes(tree_);
  }

 private:
  KdTree tree_;
  std::vector<Triangle> leaf_tris_;
  std::size_t triangles_;
};

}  // namespace

std::unique_ptr<Structure> make_kdtree_structure(const Mesh& mesh, const BuildOptions& options,
                                                 ThreadPool&) {
  return std::unique_ptr<Structure>(new KdTreeStructure(mesh, options));
}

}  // namespace hitscan
