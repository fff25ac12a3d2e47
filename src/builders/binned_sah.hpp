// Binned SAH BVH2 builder (Wald 2007): the default BVH builder.
#pragma once

#include <cstdint>
#include <span>

#include "builders/cost_model.hpp"
#include "builders/prim_ref.hpp"
#include "hitscan/options.hpp"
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
  /// Nodes of this many primitives or fewer take the exact SAH sweep over their sorted
  /// centroids instead of the bins (0 = bins everywhere): there, clearing and sweeping
  /// 3 * bin_count bins costs more than sorting a few centroids, and the sweep evaluates
  /// every split the bins could. 6 took the fewest instructions on Sibenik (callgrind: 209M
  /// per build against 224M for 0 and 222M for 16).
  std::uint32_t sweep_threshold = 6;
  /// Lets the caller stop the build (hitscan/options.hpp); null: never stops.
  Interrupt* interrupt = nullptr;
};

/// Reorders refs; the leaves of the returned tree index the new order.
Bvh2 build_binned_sah(std::span<PrimRef> refs, const BinnedSahConfig& config, ThreadPool& pool);

}  // namespace hitscan
