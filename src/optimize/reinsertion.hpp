// Insertion-based optimisation of a binary BVH (Bittner, Hapala and Havran 2013, "Fast
// Insertion-Based Optimization of Bounding Volume Hierarchies"): a post-pass over any Bvh2
// (median, binned, sweep, sbvh) that lowers its SAH cost by removing badly placed subtrees
// and reinserting them where they cost least.
#pragma once

#include <cstdint>

#include "builders/cost_model.hpp"
#include "hitscan/options.hpp"
#include "layouts/bvh2.hpp"
#include "parallel/thread_pool.hpp"

namespace hitscan {

struct ReinsertionConfig {
  /// Fraction of the inner nodes removed and reinserted per batch (the paper's ~1%).
  float batch_fraction = 0.01f;
  /// Stop after this many batches (0 = no limit: run until the SAH stops improving).
  std::uint32_t max_iterations = 0;
  /// Stop after this many seconds of optimisation (0 = no limit). The one setting that makes
  /// the result depend on the machine.
  double time_budget_seconds = 0.0;
  /// Stop when three batches in a row each lower the SAH cost by less than this fraction.
  double min_relative_gain = 1e-3;
  SahCosts costs;
  /// Threads (0 = all); the result is the same for any thread count.
  unsigned threads = 0;
  /// Lets the caller stop the optimisation (hitscan/options.hpp); null: never stops.
  Interrupt* interrupt = nullptr;
};

/// What an optimisation did, for stats and the notes.
struct ReinsertionReport {
  std::uint32_t iterations = 0;  // batches run
  double sah_before = 0, sah_after = 0;
  double seconds = 0;
};

/// An optimised copy of bvh: the same leaves (prim_ids ranges and their contents, duplicated
/// references included), inner nodes rearranged, depth-first again, depth within
/// bvh2_max_depth (or the input's depth, were it deeper), SAH cost never above the input's.
/// Deterministic.
/// Each batch ranks the inner nodes by A(N) * M_sum * M_min and takes the worst not yet taken
/// in the current round (a round ends when too few are left); a move that would not lower
/// the cost is undone. Trees with fewer than two inner nodes are returned as they are.
Bvh2 optimize_reinsertion(const Bvh2& bvh, const ReinsertionConfig& config, ThreadPool& pool,
                          ReinsertionReport* report = nullptr);

}  // namespace hitscan
