// The interface every registered structure implements, and the per-ray adapter most of them
// use: a structure only has to provide `trace<Policy>(RayQuery&)` and its statistics.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <type_traits>
#include <vector>

#include "builders/cost_model.hpp"
#include "hitscan/accel.hpp"
#include "parallel/thread_pool.hpp"
#include "query/archive.hpp"
#include "traversal/batch.hpp"

namespace hitscan {

class Structure {
 public:
  virtual ~Structure() = default;
  /// Closest hits for rays [begin, end); rays are already validated. Counts the work per ray
  /// when counters is not null.
  virtual void intersect(const RayBatchView& rays, std::size_t begin, std::size_t end,
                         const HitBatchView& hits, const CounterBatchView* counters) const = 0;
  /// Any hit for rays [begin, end): out[i] = 1 when blocked.
  virtual void occluded(const RayBatchView& rays, std::size_t begin, std::size_t end,
                        std::uint8_t* out, const CounterBatchView* counters) const = 0;
  /// Whether intersect_all() is implemented (the trees and naive; not dacrt or cuda.bvh2).
  virtual bool supports_all_hits() const { return false; }
  /// Every hit of rays [begin, end) (the AllHits policy), handed to sink ray by ray.
  virtual void intersect_all(const RayBatchView& /*rays*/, std::size_t /*begin*/,
                             std::size_t /*end*/, HitSink& /*sink*/) const {}
  /// Rays per work item of a batch of `count` rays. Small items balance the load of
  /// ray-by-ray kernels; batch algorithms (dacrt) amortise work over the rays of an item and
  /// want large ones. It must not depend on the thread count: for a batch algorithm the
  /// items decide the answers to ties and the work counted per ray.
  virtual std::size_t ray_grain(std::size_t /*count*/) const { return 256; }
  /// Fills the node/leaf/depth/memory and cheap quality fields of stats, at build time.
  virtual void fill_stats(AccelStats& stats) const = 0;
  /// Fills the expensive quality figures (EPO); called once, on the first stats() request.
  virtual void fill_quality(AccelStats& /*stats*/, ThreadPool& /*pool*/,
                            Interrupt* /*interrupt*/) const {}
  /// Refits the stored tree to `mesh`, the build's faces with moved vertices (Accel::update):
  /// boxes and the leaves' triangle copies recomputed, topology kept. false, changing
  /// nothing: this structure has no tree to refit and must be rebuilt.
  virtual bool refit(const Mesh& /*mesh*/, ThreadPool& /*pool*/, unsigned /*threads*/) {
    return false;
  }
  /// Appends the stored tree to out (Accel::save); the registry entry's load reads it back.
  /// Structures with no tree a build would not give again cheaply (naive, dacrt) write
  /// nothing and are rebuilt on load.
  virtual void save(ByteWriter& /*out*/) const {}
  /// The stored tree's nodes, depth first, root depth 0 (Accel::node_boxes). The default is
  /// for structures that store no tree: it throws hitscan::Error naming `name`.
  virtual std::vector<NodeBox> node_boxes(const std::string& name) const;
};

/// The four instances of a structure's queries, hit policy times counted or not, from one
/// template: Derived provides `template <class Policy, class Counters> void run(rays, begin,
/// end, hits, out, counters) const` (ClosestHit writes hits, AnyHit out). NoCounters compiles
/// the counting away, so the uncounted queries pay nothing for it.
template <typename Derived>
class PolicyStructure : public Structure {
 public:
  void intersect(const RayBatchView& rays, std::size_t begin, std::size_t end,
                 const HitBatchView& hits, const CounterBatchView* counters) const override {
    if (counters)
      self().template run<ClosestHit, RayCounters>(rays, begin, end, hits, nullptr, counters);
    else
      self().template run<ClosestHit, NoCounters>(rays, begin, end, hits, nullptr, nullptr);
  }
  void occluded(const RayBatchView& rays, std::size_t begin, std::size_t end, std::uint8_t* out,
                const CounterBatchView* counters) const override {
    if (counters)
      self().template run<AnyHit, RayCounters>(rays, begin, end, {}, out, counters);
    else
      self().template run<AnyHit, NoCounters>(rays, begin, end, {}, out, nullptr);
  }

 private:
  const Derived& self() const { return static_cast<const Derived&>(*this); }
};

/// Adapter for structures that trace one ray at a time: Derived provides
/// `template <class Policy, class Counters> void trace(RayQuery&, Counters&) const`.
template <typename Derived>
class RayByRayStructure : public PolicyStructure<RayByRayStructure<Derived>> {
 public:
  template <typename Policy, typename Counters>
  void run(const RayBatchView& rays, std::size_t begin, std::size_t end, const HitBatchView& hits,
           std::uint8_t* out, const CounterBatchView* counters) const {
    const auto& self = static_cast<const Derived&>(*this);
    trace_batch<Policy, Counters>(rays, begin, end, hits, out, counters,
                                  [&](RayQuery& q, Counters& c) { self.template trace<Policy>(q, c); });
  }
  bool supports_all_hits() const override { return true; }
  void intersect_all(const RayBatchView& rays, std::size_t begin, std::size_t end,
                     HitSink& sink) const override {
    const auto& self = static_cast<const Derived&>(*this);
    trace_all_batch(rays, begin, end, sink,
                    [&](RayQuery& q, NoCounters& c) { self.template trace<AllHits>(q, c); });
  }
};

/// One entry of the registry: a stable name, a one-line description, and how to build it.
/// The SAH costs the build options name: every structure builds and reports with these.
inline SahCosts sah_costs(const BuildOptions& options) {
  return {options.traversal_cost, options.intersection_cost};
}

struct StructureEntry {
  std::string name;
  std::string description;
  std::function<std::unique_ptr<Structure>(const Mesh&, const BuildOptions&, ThreadPool&)> build;
  /// Why it cannot be built on this machine ("" or no function: it can). Unavailable entries
  /// stay registered, so that building one names the reason, but structures() leaves them out.
  std::function<std::string()> unavailable = {};
  /// Bytes per triangle a build takes at its peak, measured on Crytek Sponza (when builds still
  /// copied the Mesh, so some 50 bytes high): the estimate the memory check
  /// (query/memory_check.hpp) compares with the memory available.
  std::size_t peak_bytes_per_triangle = 256;
  /// Reads what the structure's save() wrote, checked against the mesh (ErrorCode::io_error
  /// for a tree that is not valid for it). None: Accel::load rebuilds it from the mesh.
  std::function<std::unique_ptr<Structure>(ByteReader&, const Mesh&, const BuildOptions&)> load =
      {};
};

/// A loaded tree that fails its layout's validate(): refused, naming what is wrong.
inline void check_loaded(ByteReader& in, const char* what, const std::string& why) {
  if (!why.empty()) in.fail(what, "is not a valid tree for the mesh (" + why + ")");
}

/// The structure an Accel queries (Instances traces its meshes through it ray by ray). Valid
/// until the Accel's next update().
const Structure& accel_structure(const Accel& accel);

/// Every structure, in the order tests, benchmarks and the CLI list them.
const std::vector<StructureEntry>& registry();

/// The binary builders a wide BVH may be collapsed from (BuildOptions::collapse_from).
std::vector<std::string> collapse_sources();

/// The binary builders bvh2.optimized may start from (BuildOptions::optimize_from).
std::vector<std::string> optimize_sources();

}  // namespace hitscan
