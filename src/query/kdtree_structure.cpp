#include "query/kdtree_structure.hpp"

#include <algorithm>
#include <limits>
#include <utility>
#include <vector>

#include "builders/kdtree_sah.hpp"
#include "builders/prim_ref.hpp"
#include "query/cell_figures.hpp"
#include "query/node_boxes.hpp"
#include "traversal/kdtree.hpp"

namespace hitscan {

namespace {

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
    config.traversal_cost = options.traversal_cost;
    config.intersection_cost = options.intersection_cost;
    config.min_leaf_size = options.min_leaf_size;
    config.max_leaf_size = options.max_leaf_size;
    config.interrupt = options.interrupt;
    tree_ = build_kdtree_sah(tris, triangle_boxes(mesh), config);
    HITSCAN_ASSERT(tree_.depth() <= kdtree_max_depth);
    copy_leaf_triangles(tris);
  }
  /// Over a tree already built (a loaded one).
  KdTreeStructure(const Mesh& mesh, KdTree tree)
      : tree_(std::move(tree)), triangles_(mesh.triangle_count()) {
    copy_leaf_triangles(make_triangles(mesh));
  }
  void save(ByteWriter& out) const override {
    out.put_array(tree_.nodes);
    out.put_array(tree_.prim_ids);
    out.put(tree_.bounds);
  }

  template <typename Policy, typename Counters>
  void trace(RayQuery& q, Counters& counters) const {
    trace_kdtree<Policy>(tree_, leaf_tris_, next_mailbox(triangles_), q, counters);
  }

  void fill_stats(AccelStats& s) const override {
    s.nodes = tree_.nodes.size();
    s.memory_bytes = tree_.nodes.size() * sizeof(KdNode) +
                     tree_.prim_ids.size() * sizeof(std::uint32_t) +
                     leaf_tris_.size() * sizeof(Triangle);
    s.epo = std::numeric_limits<double>::quiet_NaN();  // defined for BVHs only
    fill_cell_stats(
        tree_.bounds,
        [&](std::uint32_t node, const Aabb& cell, auto visit) -> long {
          const KdNode& n = tree_.nodes[node];
          if (n.is_leaf()) return long(n.count());
          Aabb left, right;
          split_cell(cell, n.axis(), n.split(), left, right);
          visit(n.left_child() + 1, right), visit(n.left_child(), left);
          return -1;
        },
        s);
    HITSCAN_ASSERT(s.depth <= kdtree_max_depth);
    s.extra["references_per_triangle"] = double(tree_.prim_ids.size()) / double(triangles_);
    s.extra["empty_leaves"] =
        s.leaf_size_histogram.empty() ? 0.0 : double(s.leaf_size_histogram[0]);
  }

  std::vector<NodeBox> node_boxes(const std::string&) const override {
    return hitscan::node_boxes(tree_);
  }

 private:
  void copy_leaf_triangles(const std::vector<Triangle>& tris) {
    leaf_tris_.resize(tree_.prim_ids.size());
    for (std::size_t k = 0; k < leaf_tris_.size(); ++k) leaf_tris_[k] = tris[tree_.prim_ids[k]];
  }

  KdTree tree_;
  std::vector<Triangle> leaf_tris_;
  std::size_t triangles_;
};

}  // namespace

std::unique_ptr<Structure> make_kdtree_structure(const Mesh& mesh, const BuildOptions& options,
                                                 ThreadPool&) {
  return std::unique_ptr<Structure>(new KdTreeStructure(mesh, options));
}

std::unique_ptr<Structure> load_kdtree_structure(ByteReader& in, const Mesh& mesh,
                                                 const BuildOptions&) {
  KdTree tree;
  tree.nodes = in.get_array<KdNode>("kd-tree nodes");
  tree.prim_ids = in.get_array<std::uint32_t>("kd-tree leaf references");
  tree.bounds = in.get<Aabb>("kd-tree bounds");
  check_loaded(in, "kd-tree", tree.validate(make_triangles(mesh)));
  if (tree.depth() > kdtree_max_depth)
    check_loaded(in, "kd-tree", "deeper than the kernel's stack");
  return std::unique_ptr<Structure>(new KdTreeStructure(mesh, std::move(tree)));
}

}  // namespace hitscan
