// cuda.bvh2 behind the Structure interface. A query is one work item (ray_grain = the whole
// batch): its rays are copied to the device, traced there and the results copied back. The
// counted queries run on the CPU instead, over the same flattened layout and through the same
// traversal code (traversal/gpu_bvh2.hpp, a lone-lane warp vote), since the device kernels
// carry no counters.
#include "query/cuda_structure.hpp"

#include <vector>

#include "builders/binned_sah.hpp"
#include "builders/prim_ref.hpp"
#include "cuda/device_bvh2.hpp"
#include "layouts/gpu_bvh2.hpp"
#include "metrics/tree_quality.hpp"
#include "query/node_boxes.hpp"
#include "traversal/batch.hpp"
#include "traversal/gpu_bvh2.hpp"

namespace hitscan {

namespace {

RayBatchView sub_batch(const RayBatchView& rays, std::size_t begin, std::size_t end) {
  RayBatchView r = rays;
  r.origins += 3 * begin;
  r.directions += 3 * begin;
  r.tmin += begin * rays.tmin_stride;
  r.tmax += begin * rays.tmax_stride;
  if (r.exclude_prim) r.exclude_prim += begin;
  r.count = end - begin;
  return r;
}

HitBatchView sub_hits(const HitBatchView& h, std::size_t begin) {
  return {h.t + begin, h.prim + begin, h.u ? h.u + begin : nullptr, h.v ? h.v + begin : nullptr};
}

class CudaBvh2Structure final : public Structure {
 public:
  CudaBvh2Structure(const Mesh& mesh, const BuildOptions& o, ThreadPool& pool)
      : costs_{o.traversal_cost, o.intersection_cost}, threads_(o.threads) {
    std::vector<PrimRef> refs = make_prim_refs(triangle_boxes(mesh));
    bvh_ = build_binned_sah(refs, {o.bin_count, o.min_leaf_size, o.max_leaf_size, costs_, o.threads},
                            pool);
    const std::vector<Triangle> tris = make_triangles(mesh);
    layout_ = flatten_gpu_bvh2(bvh_, tris);
    leaf_tris_.resize(bvh_.prim_ids.size());
    for (std::size_t k = 0; k < leaf_tris_.size(); ++k) leaf_tris_[k] = tris[bvh_.prim_ids[k]];
    config_.speculative = o.gpu_speculative;
    config_.sort_rays = o.gpu_sort_rays;
    config_.persistent = o.gpu_persistent;
    device_ = std::make_unique<cuda::DeviceBvh2>(layout_);
  }

  void intersect(const RayBatchView& rays, std::size_t begin, std::size_t end,
                 const HitBatchView& hits, const CounterBatchView* counters) const override {
    // Counted runs and excluded triangles take the host kernel over the same tree.
    if (counters || rays.exclude_prim)
      return host_run<ClosestHit>(rays, begin, end, hits, nullptr, counters);
    device_->intersect(sub_batch(rays, begin, end), sub_hits(hits, begin), config_);
  }
  void occluded(const RayBatchView& rays, std::size_t begin, std::size_t end, std::uint8_t* out,
                const CounterBatchView* counters) const override {
    if (counters || rays.exclude_prim) return host_run<AnyHit>(rays, begin, end, {}, out, counters);
    device_->occluded(sub_batch(rays, begin, end), out + begin, config_);
  }
  // One item per query: the device wants every ray at once.
  std::size_t ray_grain(std::size_t count) const override { return count > 0 ? count : 1; }

  void fill_stats(AccelStats& s) const override {
    const TreeShape shape = tree_shape(bvh_);
    s.nodes = bvh_.nodes.size();
    s.leaves = bvh_.leaf_count();
    s.depth = shape.max_depth;
    s.average_leaf_depth = shape.average_leaf_depth;
    s.leaf_size_histogram = shape.leaf_size_histogram;
    s.memory_bytes = device_->device_bytes();
    s.sah_cost = sah_cost(bvh_, costs_);
    s.predicted_nodes_per_ray = expected_node_visits(bvh_);
    s.predicted_triangles_per_ray = sah_cost(bvh_, {0.0f, 1.0f});
    s.extra["gpu_nodes"] = double(layout_.nodes.size());
    s.extra["gpu_speculative"] = config_.speculative ? 1.0 : 0.0;
    s.extra["gpu_sort_rays"] = config_.sort_rays ? 1.0 : 0.0;
    s.extra["gpu_persistent"] = config_.persistent ? 1.0 : 0.0;
  }
  void fill_quality(AccelStats& s, ThreadPool& pool, Interrupt* interrupt) const override {
    s.epo = end_point_overlap(bvh_, leaf_tris_, costs_, pool, threads_, interrupt);
  }
  // The tree the flattened layout was made from: the same boxes (tested in test_cuda_host).
  std::vector<NodeBox> node_boxes(const std::string&) const override {
    return hitscan::node_boxes(bvh_);
  }

 private:
  template <typename Policy>
  void host_run(const RayBatchView& rays, std::size_t begin, std::size_t end,
                const HitBatchView& hits, std::uint8_t* out, const CounterBatchView* counters) const {
    const auto trace = [&]<bool Speculative, typename Counters>() {
      trace_batch<Policy, Counters>(rays, begin, end, hits, out, counters,
                                    [&](RayQuery& q, Counters& c) {
        trace_gpu_bvh2_host<Policy, Speculative, true>(layout_, q, LaneVote{}, c);
      });
    };
    if (counters) {
      if (config_.speculative) trace.template operator()<true, RayCounters>();
      else trace.template operator()<false, RayCounters>();
    } else {
      if (config_.speculative) trace.template operator()<true, NoCounters>();
      else trace.template operator()<false, NoCounters>();
    }
  }

  Bvh2 bvh_;
  GpuBvh2 layout_;
  std::vector<Triangle> leaf_tris_;
  SahCosts costs_;
  unsigned threads_;
  cuda::TraceConfig config_;
  std::unique_ptr<cuda::DeviceBvh2> device_;
};

}  // namespace

std::string cuda_unavailable_reason() { return cuda::unavailable_reason(); }

std::unique_ptr<Structure> make_cuda_bvh2_structure(const Mesh& mesh, const BuildOptions& options,
                                                    ThreadPool& pool) {
  return std::make_unique<CudaBvh2Structure>(mesh, options, pool);
}

}  // namespace hitscan
