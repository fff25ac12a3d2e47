#include "query/wide_structure.hpp"

#include <cstring>
#include <limits>
#include <utility>

#include "builders/collapse.hpp"
#include "builders/prim_ref.hpp"
#include "metrics/tree_quality.hpp"
#include "optimize/refit.hpp"
#include "query/bvh2_structure.hpp"
#include "query/node_boxes.hpp"
#include "traversal/ray_order.hpp"
#include "traversal/wide.hpp"

namespace hitscan {

namespace {

/// bvh4/bvh8: a binary BVH collapsed to width N, traversed by the kernels of one instruction
/// set chosen at build time (options.kernel, or the widest this CPU runs).
template <int N>
class WideStructure final : public Structure {
 public:
  WideStructure(const Mesh& mesh, const BuildOptions& options, ThreadPool& pool)
      : WideStructure(mesh,
                      collapse_to_wide<N>(build_bvh2(options.collapse_from, mesh, options, pool),
                                          make_triangles(mesh), options.max_leaf_size),
                      options) {}
  /// Over a tree already collapsed (a loaded one); the kernels are this machine's.
  WideStructure(const Mesh& mesh, BvhN<N> bvh, const BuildOptions& options)
      : bvh_(std::move(bvh)), costs_(sah_costs(options)), packets_(options.packets),
        triangles_(mesh.triangle_count()) {
    if (options.kernel == "auto") isa_ = best_isa();
    else parse_isa(options.kernel, isa_);  // validated: known and supported
    kernels_ = &wide_kernels<N>(isa_);
  }

  void intersect(const RayBatchView& rays, std::size_t begin, std::size_t end,
                 const HitBatchView& hits, const CounterBatchView* counters) const override {
    (packets_ ? kernels_->intersect_packets : kernels_->intersect)(bvh_, rays, begin, end, hits,
                                                                   counters);
  }
  void occluded(const RayBatchView& rays, std::size_t begin, std::size_t end, std::uint8_t* out,
                const CounterBatchView* counters) const override {
    (packets_ ? kernels_->occluded_packets : kernels_->occluded)(bvh_, rays, begin, end, out,
                                                                 counters);
  }
  /// Windows that the packet kernels may reorder (traversal/ray_order.hpp).
  std::size_t ray_grain(std::size_t count) const override {
    return packets_ ? ray_order_window(count) : Structure::ray_grain(count);
  }
  bool supports_all_hits() const override { return true; }
  void intersect_all(const RayBatchView& rays, std::size_t begin, std::size_t end,
                     HitSink& sink) const override {
    kernels_->intersect_all(bvh_, rays, begin, end, sink);
  }
  void fill_stats(AccelStats& s) const override {
    const WideQuality q = wide_quality(bvh_, costs_);
    s.kernel = isa_name(isa_);
    // As for binary trees, nodes counts what a ray can enter: wide nodes and leaves.
    s.leaves = bvh_.leaf_count();
    s.nodes = bvh_.nodes.size() + s.leaves;
    s.extra["wide_nodes"] = double(bvh_.nodes.size());
    s.depth = q.shape.max_depth;
    HITSCAN_ASSERT(s.depth <= wide_max_depth + 1);
    s.average_leaf_depth = q.shape.average_leaf_depth;
    s.leaf_size_histogram = q.shape.leaf_size_histogram;
    s.memory_bytes = bvh_.nodes.size() * sizeof(WideNode<N>) + bvh_.blocks.size() * sizeof(Tri4);
    s.sah_cost = q.sah_cost;
    s.epo = std::numeric_limits<double>::quiet_NaN();  // defined here for binary trees only
    s.predicted_nodes_per_ray = q.expected_node_visits;
    s.predicted_triangles_per_ray = q.expected_triangle_tests;
    s.extra["block_fill"] = q.block_fill;
    s.extra["references_per_triangle"] =
        q.block_fill * 4.0 * double(bvh_.blocks.size()) / double(triangles_);
    s.extra["width"] = N;
    s.extra["packets"] = packets_ ? 1.0 : 0.0;
  }
  std::vector<NodeBox> node_boxes(const std::string&) const override {
    return hitscan::node_boxes(bvh_);
  }
  bool refit(const Mesh& mesh, ThreadPool& pool, unsigned threads) override {
    hitscan::refit(bvh_, mesh, make_triangles(mesh), pool, threads);
    return true;
  }
  void save(ByteWriter& out) const override {
    out.put_array(bvh_.nodes);
    out.put_array(bvh_.blocks);
    out.put(bvh_.root_box);
  }

 private:
  BvhN<N> bvh_;
  SahCosts costs_;
  bool packets_;
  std::size_t triangles_;
  Isa isa_ = Isa::scalar;
  const WideKernels<N>* kernels_ = nullptr;
};

}  // namespace

template <int N>
std::unique_ptr<Structure> make_wide_structure(const Mesh& mesh, const BuildOptions& options,
                                               ThreadPool& pool) {
  return std::make_unique<WideStructure<N>>(mesh, options, pool);
}

template <int N>
std::unique_ptr<Structure> load_wide_structure(ByteReader& in, const Mesh& mesh,
                                               const BuildOptions& options) {
  BvhN<N> bvh;
  bvh.nodes = in.get_array<WideNode<N>>("wide nodes");
  bvh.blocks = in.get_array<Tri4>("wide triangle blocks");
  bvh.root_box = in.get<Aabb>("wide root box");
  check_loaded(in, "wide tree",
               bvh.validate(mesh.triangle_count(), triangle_boxes(mesh), References::duplicated));
  // The blocks' vertices are the mesh's, as the kernels test them (NaN for degenerate ones).
  const std::vector<Triangle> tris = make_triangles(mesh);
  for (const Tri4& block : bvh.blocks)
    for (int lane = 0; lane < 4; ++lane) {
      if (block.id[lane] == wide_padding_id) continue;
      const Triangle& t = tris[block.id[lane]];
      const Vec3f v[3] = {t.p0, t.p1, t.p2};
      for (int vert = 0; vert < 3; ++vert)
        for (int a = 0; a < 3; ++a) {
          const float expected = v[vert][a];
          if (std::memcmp(&block.p[vert][a][lane], &expected, sizeof(float)) != 0)
            check_loaded(in, "wide triangle blocks", "a block's vertices differ from the mesh's");
        }
    }
  if (wide_quality(bvh, sah_costs(options)).shape.max_depth > wide_max_depth + 1)
    check_loaded(in, "wide tree", "deeper than the kernels' stack");
  return std::make_unique<WideStructure<N>>(mesh, std::move(bvh), options);
}

template std::unique_ptr<Structure> load_wide_structure<4>(ByteReader&, const Mesh&,
                                                           const BuildOptions&);
template std::unique_ptr<Structure> load_wide_structure<8>(ByteReader&, const Mesh&,
                                                           const BuildOptions&);

template std::unique_ptr<Structure> make_wide_structure<4>(const Mesh&, const BuildOptions&,
                                                           ThreadPool&);
template std::unique_ptr<Structure> make_wide_structure<8>(const Mesh&, const BuildOptions&,
                                                           ThreadPool&);

}  // namespace hitscan
