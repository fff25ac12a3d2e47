// Binned SAH BVH2 builder (Wald 2007): the default BVH builder.
#pragma once

#include <cstdint>
#include <span>

#include "builders/cost_model.hpp"
#include "builders/prim_ref.hpp"
#include "layouts/bvh2.hpp"
#include "parallel/thread_pool.hpp"

namespace hitscan {

struct BinnedSahConfig {
  /// Bins per axis; more bins find better splits, at a build cost linear in the bin count.
  std::uint32_t bin_count = 16;
  /// Nodes with this many primitives or fewer always become leaves.
  std::uint32_t min_leaf_size = 1;
  /// Nodes with more primitives are always split, whatever the SAH says.
  std::uint32_t max_leaf_size = 8;
  SahCosts costs;
  /// Threads for the build (0 = all).
  unsigned threads = 0;
};

/// Reorders refs; the leaves of the returned tree index the new order.
Bvh2 build_binned_sah(std::span<PrimRef> refs, const BinnedSahConfig& config, ThreadPool& pool);

}  // namespace hitscan
