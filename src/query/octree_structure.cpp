#include "query/octree_structure.hpp"

#include <algorithm>
#include <limits>
#include <vector>

#include "builders/octree.hpp"
#include "query/node_boxes.hpp"
#include "traversal/octree.hpp"

namespace hitscan {

namespace {

class OctreeStructure final : public RayByRayStructure<OctreeStructure> {
 public:
  OctreeStructure(const Mesh& mesh, const BuildOptions& options)
      : traversal_cost_(options.traversal_cost), intersection_cost_(options.intersection_cost),
        triangles_(mesh.triangle_count()) {
    const std::vector<Triangle> tris = make_triangles(mesh);
    OctreeConfig config;
    config.max_leaf_size = options.max_leaf_size;
    config.traversal_cost = options.traversal_cost;
    config.intersection_cost = options.intersection_cost;
    config.interrupt = options.interrupt;
    if (mesh.triangle_count() > 0) config.cover = {mesh.bounds_min(), mesh.bounds_max()};
    tree_ = build_octree(tris, config);
    leaf_tris_.resize(tree_.prim_ids.size());
    for (std::size_t k = 0; k < leaf_tris_.size(); ++k) leaf_tris_[k] = tris[tree_.prim_ids[k]];
  }

  template <typename Policy, typename Counters>
  void trace(RayQuery& q, Counters& counters) const {
    trace_octree<Policy>(tree_, leaf_tris_, q, counters);
  }

  // Cost prediction for space subdivisions (Aronov, Bronnimann, Chang and Chiang 2005): a
  // random line meeting the root meets a cell with probability S(cell) / S(root).
  void fill_stats(AccelStats& s) const override {
    struct Visit {
      std::uint32_t node;
      Aabb cell;
      std::size_t depth;
    };
    const double root_area = tree_.root.half_area();
    double inner_area = 0, node_area = 0, leaf_tris_area = 0, leaf_depths = 0;
    std::size_t leaves = 0, depth = 0;
    std::vector<std::size_t> histogram;
    std::vector<Visit> stack{{0u, tree_.root, 1u}};
    while (!stack.empty()) {
      const Visit v = stack.back();
      stack.pop_back();
      const OctreeNode& n = tree_.nodes[v.node];
      const double area = v.cell.half_area();
      node_area += area;
      depth = std::max(depth, v.depth);
      if (n.is_leaf()) {
        ++leaves;
        leaf_depths += double(v.depth);
        leaf_tris_area += area * n.count();
        if (histogram.size() <= n.count()) histogram.resize(n.count() + 1, 0);
        ++histogram[n.count()];
        continue;
      }
      inner_area += area;
      for (int c = 0; c < 8; ++c)
        if (n.mask() >> c & 1) stack.push_back({n.child(c), octree_child_box(v.cell, c), v.depth + 1});
    }
    HITSCAN_ASSERT(depth <= octree_max_depth);
    s.nodes = tree_.nodes.size();
    s.leaves = leaves;
    s.depth = depth;
    s.average_leaf_depth = leaf_depths / double(leaves);
    s.leaf_size_histogram = histogram;
    s.memory_bytes = tree_.nodes.size() * sizeof(OctreeNode) +
                     tree_.prim_ids.size() * sizeof(std::uint32_t) +
                     leaf_tris_.size() * sizeof(Triangle);
    s.epo = std::numeric_limits<double>::quiet_NaN();  // undefined for space subdivisions
    if (root_area > 0) {
      s.predicted_nodes_per_ray = node_area / root_area;
      s.predicted_triangles_per_ray = leaf_tris_area / root_area;
      s.sah_cost = traversal_cost_ * inner_area / root_area +
                   intersection_cost_ * s.predicted_triangles_per_ray;
    }
    s.extra["references_per_triangle"] =
        triangles_ ? double(tree_.prim_ids.size()) / double(triangles_) : 0.0;
    s.extra["pad_over_root_side"] = double(tree_.pad) / double(tree_.root.extent().x);
  }

  std::vector<NodeBox> node_boxes(const std::string&) const override {
    return hitscan::node_boxes(tree_);
  }

 private:
  Octree tree_;
  std::vector<Triangle> leaf_tris_;
  float traversal_cost_, intersection_cost_;
  std::size_t triangles_;
};

}  // namespace

std::unique_ptr<Structure> make_octree_structure(const Mesh& mesh, const BuildOptions& options,
                                                 ThreadPool&) {
  return std::unique_ptr<Structure>(new OctreeStructure(mesh, options));
}

}  // namespace hitscan
