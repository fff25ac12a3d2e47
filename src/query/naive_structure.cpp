#include "query/naive_structure.hpp"

#include <vector>

#include "traversal/naive.hpp"

namespace hitscan {

namespace {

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

}  // namespace

std::unique_ptr<Structure> make_naive_structure(const Mesh& mesh, const BuildOptions& options,
                                                ThreadPool&) {
  return std::make_unique<NaiveStructure>(mesh, options);
}

}  // namespace hitscan
