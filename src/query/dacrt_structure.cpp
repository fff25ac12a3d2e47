#include "query/dacrt_structure.hpp"

#include <algorithm>
#include <limits>
#include <vector>

#include "builders/prim_ref.hpp"
#include "traversal/batch.hpp"
#include "traversal/dacrt.hpp"

namespace hitscan {

namespace {

/// The most rays traced in one recursion: bounds the per-call memory (about 110 bytes a ray)
/// while keeping the top levels' passes over the triangles amortised over many rays.
constexpr std::size_t max_batch_rays = std::size_t(1) << 18;
/// The fewest rays per work item (all of them in smaller batches).
constexpr std::size_t min_batch_rays = 16384;

class DacrtStructure final : public PolicyStructure<DacrtStructure> {
 public:
  DacrtStructure(const Mesh& mesh, const BuildOptions& options, bool ray_sampling)
      : tris_(make_triangles(mesh)) {
    config_.ray_sampling = ray_sampling;
    config_.traversal_cost = options.traversal_cost;
    config_.intersection_cost = options.intersection_cost;
    // Degenerate triangles are never hit: they are left out of the recursion altogether.
    const std::vector<Aabb> boxes = triangle_boxes(mesh);
    for (std::uint32_t i = 0; i < tris_.size(); ++i)
      if (!mesh.is_degenerate(i)) refs_.push_back({boxes[i], i}), bounds_.extend(boxes[i]);
  }

  // Large items: the recursion's top levels cost a pass over every triangle per item,
  // whatever its number of rays (measured: docs/results/README.md, DACRT, "Items"). Eight
  // items still spread a batch over a few cores.
  std::size_t ray_grain(std::size_t count) const override {
    return std::clamp(count / 8, min_batch_rays, max_batch_rays);
  }

  // No tree: the figures of a built structure are zero, its predictions undefined.
  void fill_stats(AccelStats& s) const override {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    s.memory_bytes = tris_.size() * sizeof(Triangle) + refs_.size() * sizeof(DacrtRef);
    s.sah_cost = nan;
    s.epo = nan;
    s.predicted_nodes_per_ray = nan;
    s.predicted_triangles_per_ray = nan;
    s.extra["leaf_pairs"] = double(config_.leaf_pairs);
    s.extra["leaf_triangles"] = double(config_.leaf_triangles);
    s.extra["split_candidates"] = config_.candidates;
    s.extra["ray_samples"] = config_.ray_sampling ? double(config_.samples) : 0.0;
  }

  /// Traces rays [begin, end) in items of ray_grain rays, each through one recursion.
  template <typename Policy, typename Counters>
  void run(const RayBatchView& rays, std::size_t begin, std::size_t end, const HitBatchView& hits,
           std::uint8_t* out, const CounterBatchView* counters) const {
    // One thread gets the whole batch in one call: cut it into the same items as many would.
    const std::size_t grain = ray_grain(rays.count);
    std::vector<DacrtRay> batch;
    std::vector<Counters> work;
    for (std::size_t first = begin; first < end; first += grain) {
      const std::size_t last = std::min(end, first + grain);
      batch.resize(last - first);
      work.assign(last - first, Counters{});
      for (std::size_t i = first; i < last; ++i) {
        DacrtRay& r = batch[i - first];
        r.q = ray_query(rays, i);
        r.wr = WatertightRay::make(r.q.org, r.q.dir);
        r.br = BoxRay::make(r.q.org, r.q.dir);
      }
      DacrtTracer<Policy, Counters>(tris_, config_, batch, work).trace(refs_, bounds_);
      for (std::size_t i = first; i < last; ++i)
        store_result<Policy>(i, batch[i - first].q, work[i - first], hits, out, counters);
    }
  }

 private:
  std::vector<Triangle> tris_;
  std::vector<DacrtRef> refs_;  // the non-degenerate triangles
  Aabb bounds_;
  DacrtConfig config_;
};

}  // namespace

std::unique_ptr<Structure> make_dacrt_structure(const Mesh& mesh, const BuildOptions& options,
                                                bool ray_sampling) {
  return std::unique_ptr<Structure>(new DacrtStructure(mesh, options, ray_sampling));
}

}  // namespace hitscan
