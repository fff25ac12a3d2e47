#include "query/octree_structure.hpp"

#include <algorithm>
#include <limits>
#include <utility>
#include <vector>

#include "builders/octree.hpp"
#include "query/cell_figures.hpp"
#include "query/node_boxes.hpp"
#include "traversal/octree.hpp"

namespace hitscan {

namespace {

class OctreeStructure final : public RayByRayStructure<OctreeStructure> {
 public:
  OctreeStructure(const Mesh& mesh, const BuildOptions& options)
      : triangles_(mesh.triangle_count()) {
    const std::vector<Triangle> tris = make_triangles(mesh);
    OctreeConfig config;
    config.max_leaf_size = options.max_leaf_size;
    config.traversal_cost = options.traversal_cost;
    config.intersection_cost = options.intersection_cost;
    config.interrupt = options.interrupt;
    if (mesh.triangle_count() > 0) config.cover = {mesh.bounds_min(), mesh.bounds_max()};
    tree_ = build_octree(tris, config);
    copy_leaf_triangles(tris);
  }
  /// Over a tree already built (a loaded one).
  OctreeStructure(const Mesh& mesh, Octree tree)
      : tree_(std::move(tree)), triangles_(mesh.triangle_count()) {
    copy_leaf_triangles(make_triangles(mesh));
  }
  void save(ByteWriter& out) const override {
    out.put(tree_.root);
    out.put(tree_.pad);
    out.put_array(tree_.nodes);
    out.put_array(tree_.prim_ids);
  }

  template <typename Policy, typename Counters>
  void trace(RayQuery& q, Counters& counters) const {
    trace_octree<Policy>(tree_, leaf_tris_, q, counters);
  }

  void fill_stats(AccelStats& s) const override {
    s.nodes = tree_.nodes.size();
    s.memory_bytes = tree_.nodes.size() * sizeof(OctreeNode) +
                     tree_.prim_ids.size() * sizeof(std::uint32_t) +
                     leaf_tris_.size() * sizeof(Triangle);
    s.epo = std::numeric_limits<double>::quiet_NaN();  // undefined for space subdivisions
    fill_cell_stats(
        tree_.root,
        [&](std::uint32_t node, const Aabb& cell, auto visit) -> long {
          const OctreeNode& n = tree_.nodes[node];
          if (n.is_leaf()) return long(n.count());
          for (int c = 0; c < 8; ++c)
            if (n.mask() >> c & 1) visit(n.child(c), octree_child_box(cell, c));
          return -1;
        },
        s);
    HITSCAN_ASSERT(s.depth <= octree_max_depth);
    s.extra["references_per_triangle"] =
        triangles_ ? double(tree_.prim_ids.size()) / double(triangles_) : 0.0;
    s.extra["pad_over_root_side"] = double(tree_.pad) / double(tree_.root.extent().x);
  }

  std::vector<NodeBox> node_boxes(const std::string&) const override {
    return hitscan::node_boxes(tree_);
  }

 private:
  void copy_leaf_triangles(const std::vector<Triangle>& tris) {
    leaf_tris_.resize(tree_.prim_ids.size());
    for (std::size_t k = 0; k < leaf_tris_.size(); ++k) leaf_tris_[k] = tris[tree_.prim_ids[k]];
  }

  Octree tree_;
  std::vector<Triangle> leaf_tris_;
  std::size_t triangles_;
};

}  // namespace

std::unique_ptr<Structure> make_octree_structure(const Mesh& mesh, const BuildOptions& options,
                                                 ThreadPool&) {
  return std::unique_ptr<Structure>(new OctreeStructure(mesh, options));
}

std::unique_ptr<Structure> load_octree_structure(ByteReader& in, const Mesh& mesh,
                                                 const BuildOptions&) {
  Octree tree;
  tree.root = in.get<Aabb>("octree root cell");
  tree.pad = in.get<float>("octree pad");
  tree.nodes = in.get_array<OctreeNode>("octree nodes");
  tree.prim_ids = in.get_array<std::uint32_t>("octree leaf references");
  if (tree.nodes.empty()) check_loaded(in, "octree", "no root node");
  check_loaded(in, "octree", tree.validate(make_triangles(mesh)));
  return std::unique_ptr<Structure>(new OctreeStructure(mesh, std::move(tree)));
}

}  // namespace hitscan
