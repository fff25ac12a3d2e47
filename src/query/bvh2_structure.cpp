#include "query/bvh2_structure.hpp"

#include <utility>

#include "builders/binned_sah.hpp"
#include "builders/median.hpp"
#include "builders/prim_ref.hpp"
#include "builders/spatial_split.hpp"
#include "builders/sweep_sah.hpp"
#include "metrics/tree_quality.hpp"
#include "optimize/refit.hpp"
#include "optimize/reinsertion.hpp"
#include "query/node_boxes.hpp"
#include "traversal/bvh2.hpp"

namespace hitscan {

namespace {

/// Any BVH2 builder plus the shared ordered traversal; triangles stored in leaf order.
class Bvh2Structure final : public RayByRayStructure<Bvh2Structure> {
 public:
  Bvh2Structure(const Mesh& mesh, Bvh2 bvh, const BuildOptions& options)
      : bvh_(std::move(bvh)), costs_(sah_costs(options)), threads_(options.threads),
        triangles_(mesh.triangle_count()) {
    const std::vector<Triangle> tris = make_triangles(mesh);
    leaf_tris_.resize(bvh_.prim_ids.size());
    for (std::size_t k = 0; k < leaf_tris_.size(); ++k) leaf_tris_[k] = tris[bvh_.prim_ids[k]];
  }

  template <typename Policy, typename Counters>
  void trace(RayQuery& q, Counters& counters) const {
    trace_bvh2<Policy>(bvh_, leaf_tris_, q, counters);
  }
  void fill_stats(AccelStats& s) const override {
    const TreeShape shape = tree_shape(bvh_);
    s.nodes = bvh_.nodes.size();
    s.leaves = bvh_.leaf_count();
    s.depth = shape.max_depth;
    HITSCAN_ASSERT(s.depth <= bvh2_max_depth);
    s.average_leaf_depth = shape.average_leaf_depth;
    s.leaf_size_histogram = shape.leaf_size_histogram;
    s.memory_bytes = bvh_.nodes.size() * sizeof(Bvh2Node) +
                     bvh_.prim_ids.size() * sizeof(std::uint32_t) +
                     leaf_tris_.size() * sizeof(Triangle);
    s.sah_cost = sah_cost(bvh_, costs_);
    s.predicted_nodes_per_ray = expected_node_visits(bvh_);
    s.predicted_triangles_per_ray = sah_cost(bvh_, {0.0f, 1.0f});
    s.extra["references_per_triangle"] = double(bvh_.prim_ids.size()) / double(triangles_);
  }
  void fill_quality(AccelStats& s, ThreadPool& pool, Interrupt* interrupt) const override {
    s.epo = end_point_overlap(bvh_, leaf_tris_, costs_, pool, threads_, interrupt);
  }
  std::vector<NodeBox> node_boxes(const std::string&) const override {
    return hitscan::node_boxes(bvh_);
  }
  void save(ByteWriter& out) const override {
    out.put_array(bvh_.nodes);
    out.put_array(bvh_.prim_ids);
  }
  bool refit(const Mesh& mesh, ThreadPool& pool, unsigned threads) override {
    const std::vector<Triangle> tris = make_triangles(mesh);
    hitscan::refit(bvh_, mesh, pool, threads);
    pool.parallel_for(leaf_tris_.size(), 4096, threads, [&](std::size_t b, std::size_t e) {
      for (std::size_t k = b; k < e; ++k) leaf_tris_[k] = tris[bvh_.prim_ids[k]];
    });
    return true;
  }

 private:
  Bvh2 bvh_;
  std::vector<Triangle> leaf_tris_;
  SahCosts costs_;
  unsigned threads_;
  std::size_t triangles_;
};

/// The binary builders, by registry name: bvh2.* structures, the wide BVHs' collapse_from and
/// bvh2.optimized's optimize_from.
using Bvh2Builder = Bvh2 (*)(const Mesh&, std::vector<PrimRef>&, const BuildOptions&, ThreadPool&);
struct Bvh2BuilderEntry {
  const char* name;
  const char* description;
  Bvh2Builder build;
};

/// Builds the named binary BVH from refs (which it may reorder).
Bvh2 build_bvh2(const std::string& name, const Mesh& mesh, std::vector<PrimRef>& refs,
                const BuildOptions& options, ThreadPool& pool);

constexpr Bvh2BuilderEntry bvh2_builders[] = {
    {"bvh2.median", "binary BVH, median split on the longest centroid axis",
     [](const Mesh&, std::vector<PrimRef>& refs, const BuildOptions& o, ThreadPool& pool) {
       MedianConfig config{o.max_leaf_size, o.threads};
       config.interrupt = o.interrupt;
       return build_median(refs, config, pool);
     }},
    {"bvh2.sweep", "binary BVH, full-sweep SAH over every centroid split on every axis",
     [](const Mesh&, std::vector<PrimRef>& refs, const BuildOptions& o, ThreadPool& pool) {
       SweepSahConfig config{o.min_leaf_size, o.max_leaf_size, sah_costs(o), o.threads};
       config.interrupt = o.interrupt;
       return build_sweep_sah(refs, config, pool);
     }},
    {"bvh2.binned", "binary BVH, binned SAH (Wald 2007): the default",
     [](const Mesh&, std::vector<PrimRef>& refs, const BuildOptions& o, ThreadPool& pool) {
       BinnedSahConfig config{o.bin_count, o.min_leaf_size, o.max_leaf_size, sah_costs(o),
                              o.threads};
       config.interrupt = o.interrupt;
       return build_binned_sah(refs, config, pool);
     }},
    {"bvh2.sbvh", "binary BVH with spatial splits (SBVH, Stich et al. 2009)",
     [](const Mesh& mesh, std::vector<PrimRef>& refs, const BuildOptions& o, ThreadPool& pool) {
       SpatialSplitConfig config{o.bin_count,        o.spatial_bins,  o.spatial_alpha,
                                 o.reference_budget, o.min_leaf_size, o.max_leaf_size,
                                 sah_costs(o),       o.threads};
       config.interrupt = o.interrupt;
       return build_spatial_split(refs, make_triangles(mesh), config, pool);
     }},
    {optimized_name,
     "binary BVH improved by insertion-based optimisation (Bittner et al. 2013)",
     [](const Mesh& mesh, std::vector<PrimRef>& refs, const BuildOptions& o, ThreadPool& pool) {
       ReinsertionConfig config;
       config.max_iterations = o.optimize_iterations;
       config.time_budget_seconds = o.optimize_seconds;
       config.costs = sah_costs(o);
       config.threads = o.threads;
       config.interrupt = o.interrupt;
       return optimize_reinsertion(build_bvh2(o.optimize_from, mesh, refs, o, pool), config,
                                   pool);
     }},
};

Bvh2 build_bvh2(const std::string& name, const Mesh& mesh, std::vector<PrimRef>& refs,
                const BuildOptions& options, ThreadPool& pool) {
  for (const auto& b : bvh2_builders)
    if (name == b.name) return b.build(mesh, refs, options, pool);
  HITSCAN_ASSERT(false);  // validate_build_options checked the name
  return {};
}

}  // namespace

Bvh2 build_bvh2(const std::string& name, const Mesh& mesh, const BuildOptions& options,
                ThreadPool& pool) {
  std::vector<PrimRef> refs = make_prim_refs(mesh);
  return build_bvh2(name, mesh, refs, options, pool);
}

std::unique_ptr<Structure> load_bvh2_structure(ByteReader& in, const Mesh& mesh,
                                               const BuildOptions& options) {
  Bvh2 bvh;
  bvh.nodes = in.get_array<Bvh2Node>("bvh2 nodes");
  bvh.prim_ids = in.get_array<std::uint32_t>("bvh2 leaf references");
  // Duplicated: the weaker check holds for every builder's trees, spatial splits included.
  check_loaded(in, "bvh2 tree",
               bvh.validate(mesh.triangle_count(), triangle_boxes(mesh), References::duplicated));
  if (bvh.depth() > bvh2_max_depth) check_loaded(in, "bvh2 tree", "deeper than the kernels' stack");
  return std::make_unique<Bvh2Structure>(mesh, std::move(bvh), options);
}

std::vector<std::pair<std::string, std::string>> bvh2_structure_names() {
  std::vector<std::pair<std::string, std::string>> out;
  for (const auto& b : bvh2_builders) out.emplace_back(b.name, b.description);
  return out;
}

std::unique_ptr<Structure> make_bvh2_structure(const std::string& name, const Mesh& mesh,
                                               const BuildOptions& options, ThreadPool& pool) {
  return std::make_unique<Bvh2Structure>(mesh, build_bvh2(name, mesh, options, pool), options);
}

std::vector<std::string> collapse_sources() {
  std::vector<std::string> names;
  for (const auto& b : bvh2_builders) names.push_back(b.name);
  return names;
}

std::vector<std::string> optimize_sources() {
  std::vector<std::string> names;
  for (const auto& b : bvh2_builders)
    if (std::string(b.name) != optimized_name) names.push_back(b.name);
  return names;
}

}  // namespace hitscan
