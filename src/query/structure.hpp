// The interface every registered structure implements, and the per-ray adapter most of them
// use: a structure only has to provide `trace<Policy>(RayQuery&)` and its statistics.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <type_traits>
#include <vector>

#include "hitscan/accel.hpp"
#include "parallel/thread_pool.hpp"
#include "traversal/hit_policy.hpp"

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
  /// Fills the node/leaf/depth/memory and cheap quality fields of stats, at build time.
  virtual void fill_stats(AccelStats& stats) const = 0;
  /// Fills the expensive quality figures (EPO); called once, on the first stats() request.
  virtual void fill_quality(AccelStats& /*stats*/, ThreadPool& /*pool*/) const {}
};

inline RayQuery make_query(const RayBatchView& rays, std::size_t i) {
  RayQuery q;
  q.org = rays.origin(i);
  q.dir = rays.direction(i);
  q.tmin = rays.t_min(i);
  q.tmax = rays.t_max(i);
  return q;
}

/// Adapter for structures that trace one ray at a time: Derived provides
/// `template <class Policy, class Counters> void trace(RayQuery&, Counters&) const`.
template <typename Derived>
class RayByRayStructure : public Structure {
 public:
  void intersect(const RayBatchView& rays, std::size_t begin, std::size_t end,
                 const HitBatchView& hits, const CounterBatchView* counters) const override {
    if (counters) run<ClosestHit, RayCounters>(rays, begin, end, hits, nullptr, counters);
    else run<ClosestHit, NoCounters>(rays, begin, end, hits, nullptr, nullptr);
  }
  void occluded(const RayBatchView& rays, std::size_t begin, std::size_t end, std::uint8_t* out,
                const CounterBatchView* counters) const override {
    if (counters) run<AnyHit, RayCounters>(rays, begin, end, {}, out, counters);
    else run<AnyHit, NoCounters>(rays, begin, end, {}, out, nullptr);
  }

 private:
  template <typename Policy, typename Counters>
  void run(const RayBatchView& rays, std::size_t begin, std::size_t end, const HitBatchView& hits,
           std::uint8_t* out, const CounterBatchView* counters) const {
    const auto& self = static_cast<const Derived&>(*this);
    for (std::size_t i = begin; i < end; ++i) {
      RayQuery q = make_query(rays, i);
      Counters c;
      self.template trace<Policy>(q, c);
      const bool found = q.found();
      if constexpr (Policy::stop_at_first_hit) {
        out[i] = found ? 1 : 0;
      } else {
        hits.t[i] = found ? q.hit.t : std::numeric_limits<float>::infinity();
        hits.prim[i] = found ? static_cast<std::int32_t>(q.prim) : invalid_prim;
        if (hits.u) hits.u[i] = found ? q.hit.u : 0.0f;
        if (hits.v) hits.v[i] = found ? q.hit.v : 0.0f;
      }
      if constexpr (std::is_same_v<Counters, RayCounters>) {
        if (counters->nodes_visited) counters->nodes_visited[i] = c.nodes;
        if (counters->boxes_tested) counters->boxes_tested[i] = c.boxes;
        if (counters->triangles_tested) counters->triangles_tested[i] = c.triangles;
      }
    }
  }
};

/// One entry of the registry: a stable name, a one-line description, and how to build it.
struct StructureEntry {
  std::string name;
  std::string description;
  std::function<std::unique_ptr<Structure>(const Mesh&, const BuildOptions&, ThreadPool&)> build;
};

/// Every structure, in the order tests, benchmarks and the CLI list them.
const std::vector<StructureEntry>& registry();

}  // namespace hitscan
