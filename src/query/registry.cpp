// The single list of named structures. Registering a structure here is the only step needed
// for the tests against naive, `hitscan bench` and `hitscan stats` to pick it up.
#include <algorithm>
#include <limits>

#include "builders/binned_sah.hpp"
#include "builders/collapse.hpp"
#include "builders/median.hpp"
#include "builders/spatial_split.hpp"
#include "builders/sweep_sah.hpp"
#include "metrics/tree_quality.hpp"
#include "optimize/reinsertion.hpp"
#include "query/structure.hpp"
#include "query/cuda_structure.hpp"
#include "query/dacrt_structure.hpp"
#include "query/kdtree_structure.hpp"
#include "query/node_boxes.hpp"
#include "query/octree_structure.hpp"
#include "traversal/bvh2.hpp"
#include "traversal/naive.hpp"
#include "traversal/wide.hpp"

namespace hitscan {

namespace {

SahCosts sah_costs(const BuildOptions& options) {
  return {options.traversal_cost, options.intersection_cost};
}

class NaiveStructure final : public RayByRayStructure<NaiveStructure> {
 public:
  NaiveStructure(const Mesh& mesh, const BuildOptions& options)
      : tris_(make_triangles(mesh)), costs_(sah_costs(options)) {}

  template <typename Policy, typename Counters>
  void trace(RayQuery& q, Counters& counters) const {
    trace_naive<Policy>(tris_, q, counters);
  }
  // The cost model sees naive as a single leaf holding every triangle.
  void fill_stats(AccelStats& s) const override {
    s.memory_bytes = tris_.size() * sizeof(Triangle);
    s.sah_cost = costs_.leaf(tris_.size());
    s.predicted_nodes_per_ray = 0;
    s.predicted_triangles_per_ray = double(tris_.size());
  }

 private:
  std::vector<Triangle> tris_;
  SahCosts costs_;
};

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

/// Builds the named binary BVH from refs (which it may reorder), or from the mesh's refs.
Bvh2 build_bvh2(const std::string& name, const Mesh& mesh, std::vector<PrimRef>& refs,
                const BuildOptions& options, ThreadPool& pool);
Bvh2 build_bvh2(const std::string& name, const Mesh& mesh, const BuildOptions& options,
                ThreadPool& pool);

constexpr const char* optimized_name = "bvh2.optimized";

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

Bvh2 build_bvh2(const std::string& name, const Mesh& mesh, const BuildOptions& options,
                ThreadPool& pool) {
  std::vector<PrimRef> refs = make_prim_refs(mesh);
  return build_bvh2(name, mesh, refs, options, pool);
}

/// bvh4/bvh8: a binary BVH collapsed to width N, traversed by the kernels of one instruction
/// set chosen at build time (options.kernel, or the widest this CPU runs).
template <int N>
class WideStructure final : public Structure {
 public:
  WideStructure(const Mesh& mesh, const BuildOptions& options, ThreadPool& pool)
      : costs_(sah_costs(options)), packets_(options.packets), triangles_(mesh.triangle_count()) {
    const Bvh2 binary = build_bvh2(options.collapse_from, mesh, options, pool);
    bvh_ = collapse_to_wide<N>(binary, make_triangles(mesh), options.max_leaf_size);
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

 private:
  BvhN<N> bvh_;
  SahCosts costs_;
  bool packets_;
  std::size_t triangles_;
  Isa isa_ = Isa::scalar;
  const WideKernels<N>* kernels_ = nullptr;
};

std::vector<StructureEntry> make_registry() {
  std::vector<StructureEntry> r;
  r.push_back({"naive", "every ray against every triangle: the reference",
               [](const Mesh& mesh, const BuildOptions& options, ThreadPool&) {
                 return std::unique_ptr<Structure>(new NaiveStructure(mesh, options));
               }});
  r.back().peak_bytes_per_triangle = 100;
  r.push_back({"dacrt",
               "divide-and-conquer ray tracing, no stored tree: rays and triangles split "
               "together (Mora 2011)",
               [](const Mesh& mesh, const BuildOptions& options, ThreadPool&) {
                 return make_dacrt_structure(mesh, options, false);
               }});
  r.back().peak_bytes_per_triangle = 200;
  r.push_back({"dacrt.sampled",
               "dacrt choosing splits by ray sampling (Nabata et al. 2013)",
               [](const Mesh& mesh, const BuildOptions& options, ThreadPool&) {
                 return make_dacrt_structure(mesh, options, true);
               }});
  r.back().peak_bytes_per_triangle = 200;
  for (const auto& b : bvh2_builders) {
    const std::string name = b.name;
    r.push_back({name, b.description,
                 [name](const Mesh& mesh, const BuildOptions& options, ThreadPool& pool) {
                   return std::unique_ptr<Structure>(
                       new Bvh2Structure(mesh, build_bvh2(name, mesh, options, pool), options));
                 }});
    r.back().peak_bytes_per_triangle = name == "bvh2.median"      ? 160
                                       : name == "bvh2.sbvh"      ? 420
                                       : name == optimized_name   ? 270
                                                                  : 210;
  }
  r.push_back({"kdtree.sah",
               "kd-tree, SAH with perfect splits in O(N log N) (Wald and Havran 2006)",
               make_kdtree_structure});
  r.back().peak_bytes_per_triangle = 450;  // 3-9 references per triangle
  r.push_back({"octree",
               "octree: 8 equal children per cell, parametric front-to-back traversal "
               "(Revelles et al. 2000)",
               make_octree_structure});
  r.back().peak_bytes_per_triangle = 460;
  r.push_back({"bvh4", "4-wide BVH collapsed from a binary one, SIMD traversal (Dammertz 2008)",
               [](const Mesh& mesh, const BuildOptions& options, ThreadPool& pool) {
                 return std::unique_ptr<Structure>(new WideStructure<4>(mesh, options, pool));
               }});
  r.back().peak_bytes_per_triangle = 270;
  r.push_back({"bvh8", "8-wide BVH collapsed from a binary one, SIMD traversal",
               [](const Mesh& mesh, const BuildOptions& options, ThreadPool& pool) {
                 return std::unique_ptr<Structure>(new WideStructure<8>(mesh, options, pool));
               }});
  r.back().peak_bytes_per_triangle = 270;
  r.push_back({"cuda.bvh2",
               "binary BVH (binned SAH, built on the CPU) traced on a CUDA GPU: while-while "
               "and speculative traversal (Aila and Laine 2009)",
               make_cuda_bvh2_structure, cuda_unavailable_reason});
  return r;
}

}  // namespace

const std::vector<StructureEntry>& registry() {
  static const std::vector<StructureEntry> entries = make_registry();
  return entries;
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

std::vector<std::string> structures() {
  std::vector<std::string> names;
  for (const auto& e : registry())
    if (!e.unavailable || e.unavailable().empty()) names.push_back(e.name);
  return names;
}

std::vector<std::pair<std::string, std::string>> structure_availability() {
  std::vector<std::pair<std::string, std::string>> out;
  for (const auto& e : registry()) out.emplace_back(e.name, e.unavailable ? e.unavailable() : "");
  return out;
}

}  // namespace hitscan
