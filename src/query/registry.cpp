// The single list of named structures. Registering a structure here is the only step needed
// for the tests against naive, `hitscan bench` and `hitscan stats` to pick it up.
#include <algorithm>

#include "builders/median.hpp"
#include "query/structure.hpp"
#include "traversal/bvh2.hpp"
#include "traversal/naive.hpp"

namespace hitscan {

namespace {

class NaiveStructure final : public RayByRayStructure<NaiveStructure> {
 public:
  explicit NaiveStructure(const Mesh& mesh) : tris_(make_triangles(mesh)) {}

  template <typename Policy>
  void trace(RayQuery& q) const {
    trace_naive<Policy>(tris_, q);
  }
  void fill_stats(AccelStats& s) const override {
    s.memory_bytes = tris_.size() * sizeof(Triangle);
  }

 private:
  std::vector<Triangle> tris_;
};

/// Any BVH2 builder plus the shared ordered traversal; triangles stored in leaf order.
class Bvh2Structure final : public RayByRayStructure<Bvh2Structure> {
 public:
  Bvh2Structure(const Mesh& mesh, Bvh2 bvh) : bvh_(std::move(bvh)) {
    const std::vector<Triangle> tris = make_triangles(mesh);
    leaf_tris_.resize(bvh_.prim_ids.size());
    for (std::size_t k = 0; k < leaf_tris_.size(); ++k) leaf_tris_[k] = tris[bvh_.prim_ids[k]];
    depth_ = bvh_.depth();
    HITSCAN_ASSERT(depth_ <= bvh2_max_depth);
  }

  template <typename Policy>
  void trace(RayQuery& q) const {
    trace_bvh2<Policy>(bvh_, leaf_tris_, q);
  }
  void fill_stats(AccelStats& s) const override {
    s.nodes = bvh_.nodes.size();
    s.leaves = bvh_.leaf_count();
    s.depth = depth_;
    s.memory_bytes = bvh_.nodes.size() * sizeof(Bvh2Node) +
                     bvh_.prim_ids.size() * sizeof(std::uint32_t) +
                     leaf_tris_.size() * sizeof(Triangle);
  }
  const Bvh2& bvh() const { return bvh_; }

 private:
  Bvh2 bvh_;
  std::vector<Triangle> leaf_tris_;
  std::size_t depth_ = 0;
};

std::vector<StructureEntry> make_registry() {
  std::vector<StructureEntry> r;
  r.push_back({"naive", "every ray against every triangle: the reference",
               [](const Mesh& mesh, const BuildOptions&, ThreadPool&) {
                 return std::unique_ptr<Structure>(new NaiveStructure(mesh));
               }});
  r.push_back({"bvh2.median", "binary BVH, median split on the longest axis, ordered traversal",
               [](const Mesh& mesh, const BuildOptions& options, ThreadPool& pool) {
                 std::vector<PrimRef> refs = make_prim_refs(triangle_boxes(mesh));
                 MedianConfig config{options.max_leaf_size, options.threads};
                 return std::unique_ptr<Structure>(
                     new Bvh2Structure(mesh, build_median(refs, config, pool)));
               }});
  return r;
}

}  // namespace

const std::vector<StructureEntry>& registry() {
  static const std::vector<StructureEntry> entries = make_registry();
  return entries;
}

std::vector<std::string> structures() {
  std::vector<std::string> names;
  for (const auto& e : registry()) names.push_back(e.name);
  return names;
}

}  // namespace hitscan
