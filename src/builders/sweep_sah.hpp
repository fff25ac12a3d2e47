// Full-sweep SAH BVH2 builder: every split between consecutive sorted centroids, on every axis.
#pragma once

#include <cstdint>
#include <span>

#include "builders/cost_model.hpp"
#include "builders/prim_ref.hpp"
#include "hitscan/options.hpp"
#include "layouts/bvh2.hpp"
#include "parallel/thread_pool.hpp"

namespace hitscan {

struct SweepSahConfig {
  /// Nodes with this many primitives or fewer always become leaves.
  std::uint32_t min_leaf_size = 1;
  /// Nodes with more primitives are always split, whatever the SAH says.
  std::uint32_t max_leaf_size = 8;
  SahCosts costs;
  /// Threads for the build (0 = all).
  unsigned threads = 0;
  /// Lets the caller stop the build (hitscan/options.hpp); null: never stops.
  Interrupt* interrupt = nullptr;
};

/// Reorders refs; the leaves of the returned tree index the new order.
Bvh2 build_sweep_sah(std::span<PrimRef> refs, const SweepSahConfig& config, ThreadPool& pool);

}  // namespace hitscan
