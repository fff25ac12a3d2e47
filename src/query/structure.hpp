// The interface every registered structure implements, and the per-ray adapter most of them
// use: a structure only has to provide `trace<Policy>(RayQuery&)` and its statistics.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "hitscan/accel.hpp"
#include "parallel/thread_pool.hpp"
#include "traversal/hit_policy.hpp"

namespace hitscan {

class Structure {
 public:
  virtual ~Structure() = default;
  /// Closest hits for rays [begin, end); rays are already validated.
  virtual void intersect(const RayBatchView& rays, std::size_t begin, std::size_t end,
                         const HitBatchView& hits) const = 0;
  /// Any hit for rays [begin, end): out[i] = 1 when blocked.
  virtual void occluded(const RayBatchView& rays, std::size_t begin, std::size_t end,
                        std::uint8_t* out) const = 0;
  /// Fills the node/leaf/depth/memory fields (and extra) of stats.
  virtual void fill_stats(AccelStats& stats) const = 0;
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
/// `template <class Policy> void trace(RayQuery&) const`.
template <typename Derived>
class RayByRayStructure : public Structure {
 public:
  void intersect(const RayBatchView& rays, std::size_t begin, std::size_t end,
                 const HitBatchView& hits) const override {
    const auto& self = static_cast<const Derived&>(*this);
    for (std::size_t i = begin; i < end; ++i) {
      RayQuery q = make_query(rays, i);
      self.template trace<ClosestHit>(q);
      const bool found = q.found();
      hits.t[i] = found ? q.hit.t : std::numeric_limits<float>::infinity();
      hits.prim[i] = found ? static_cast<std::int32_t>(q.prim) : invalid_prim;
      if (hits.u) hits.u[i] = found ? q.hit.u : 0.0f;
      if (hits.v) hits.v[i] = found ? q.hit.v : 0.0f;
    }
  }
  void occluded(const RayBatchView& rays, std::size_t begin, std::size_t end,
                std::uint8_t* out) const override {
    const auto& self = static_cast<const Derived&>(*this);
    for (std::size_t i = begin; i < end; ++i) {
      RayQuery q = make_query(rays, i);
      self.template trace<AnyHit>(q);
      out[i] = q.found() ? 1 : 0;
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
