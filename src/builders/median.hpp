// Median-split BVH2 builder: the lecture's balanced construction.
#pragma once

#include <cstdint>
#include <span>

#include "builders/prim_ref.hpp"
#include "hitscan/options.hpp"
#include "layouts/bvh2.hpp"
#include "parallel/thread_pool.hpp"

namespace hitscan {

struct MedianConfig {
  /// Max primitives per leaf; larger builds faster and shallower, traces slower.
  std::uint32_t max_leaf_size = 4;
  /// Threads for the build (0 = all).
  unsigned threads = 0;
  /// Lets the caller stop the build (hitscan/options.hpp); null: never stops.
  Interrupt* interrupt = nullptr;
};

/// Reorders refs. Each node's primitives are split at their median centroid along the longest
/// axis of the centroids' box: the first half goes left, the rest right.
Bvh2 build_median(std::span<PrimRef> refs, const MedianConfig& config, ThreadPool& pool);

}  // namespace hitscan
