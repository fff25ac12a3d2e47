// Binned SAH (Wald 2007, "On fast construction of SAH-based bounding volume hierarchies"):
// at each node the centroids fall into K equal bins per axis; one sweep over the bins' prefix
// and suffix boxes evaluates the K - 1 planes of each axis in O(K), and the primitives are
// partitioned in place by bin, so a level costs O(N) and the build O(N log N). Nodes of a few
// primitives, where clearing and sweeping 3K bins costs more than the primitives do, take the
// exact sweep over their sorted centroids instead (MacDonald and Booth 1990), which also finds
// every split the bins would. Parallel as fork-join tasks over subtrees, and near the root
// also over the primitives of a node while binning (per-chunk bins, merged: min, max and
// integer sums are exact in any order, so the tree is the same for any thread count).
#include "builders/binned_sah.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <functional>
#include <limits>
#include <vector>

#include "builders/binning.hpp"
#include "builders/top_down.hpp"
#include "parallel/interrupt.hpp"

namespace hitscan {

namespace {

// Below these sizes a task or a split of the binning costs more than it gains.
constexpr std::size_t parallel_subtree_threshold = 4096;
constexpr std::size_t parallel_binning_threshold = 1 << 15;
constexpr std::size_t binning_chunk = 1 << 13;

// The per-axis orders of the small node being split, from its sweep to its partition (the
// same thread does both, with no other node in between).
std::vector<std::uint32_t>& sweep_order() {
  thread_local std::vector<std::uint32_t> order;
  return order;
}

class BinnedSahBuilder {
 public:
  BinnedSahBuilder(std::span<PrimRef> refs, const BinnedSahConfig& config, TaskGroup& tasks,
                   NodeArena& arena)
      : refs_(refs), config_(config), tasks_(tasks), arena_(arena) {}

  void build(std::uint32_t node, std::size_t begin, std::size_t end, std::size_t depth,
             const Aabb& box, const Aabb& centroids) {
    const std::size_t n = end - begin;
    BuildNode& out = arena_[node];
    out.box = box;
    if (n >= interrupt_node_size) interrupt_.check();
    if (n <= config_.min_leaf_size) return make_leaf(out, begin, n);

    // Near the kernels' stack limit, fall back to median splits, which bound the depth.
    const bool guard_depth = depth + median_depth(n) >= bvh2_max_depth;
    const bool sweep = n <= config_.sweep_threshold;
    const ObjectSplit split = guard_depth ? ObjectSplit{}
                              : sweep     ? find_sweep_split(begin, end, box, centroids)
                                          : find_split(begin, end, box, centroids);
    if (n <= config_.max_leaf_size && !(split.cost < config_.costs.leaf(n)))
      return make_leaf(out, begin, n);

    std::size_t mid;
    int axis = split.axis;
    Aabb left_box, left_centroids, right_box, right_centroids;
    if (split.axis >= 0 && sweep) {
      mid = partition_sorted(begin, end, split, left_box, left_centroids, right_box,
                             right_centroids);
    } else if (split.axis >= 0) {
      mid = partition_object_split(refs_, begin, end, split, centroids, config_.bin_count,
                                   left_box, left_centroids, right_box, right_centroids);
    } else {  // identical centroids or depth guard: split the count in half
      axis = largest_axis(centroids.extent());
      mid = partition_median(refs_, begin, end, axis, left_box, left_centroids, right_box,
                             right_centroids);
    }
    HITSCAN_ASSERT(mid > begin && mid < end);

    const std::uint32_t left = arena_.allocate_pair();
    out.first = left;
    out.count = 0;
    out.axis = static_cast<std::uint8_t>(axis);
    interrupt_.credit_small_children(n, mid - begin, end - mid);

    if (n >= parallel_subtree_threshold && tasks_.threads() > 1) {
      tasks_.fork_join(
          [&] { build(left, begin, mid, depth + 1, left_box, left_centroids); },
          [&] { build(left + 1, mid, end, depth + 1, right_box, right_centroids); });
    } else {
      build(left, begin, mid, depth + 1, left_box, left_centroids);
      build(left + 1, mid, end, depth + 1, right_box, right_centroids);
    }
  }

  /// The build is over: progress hears its end.
  void finish() const { interrupt_.finish(); }

 private:
  static void make_leaf(BuildNode& out, std::size_t begin, std::size_t n) {
    out.first = static_cast<std::uint32_t>(begin);
    out.count = static_cast<std::uint32_t>(n);
  }

  // The best binned split, its cost made a full SAH cost (infinite when none).
  ObjectSplit find_split(std::size_t begin, std::size_t end, const Aabb& box,
                         const Aabb& centroids) const {
    const std::uint32_t k = config_.bin_count;
    thread_local std::vector<Bin> bins;
    bins.assign(3 * k, Bin{});
    if (end - begin >= parallel_binning_threshold && tasks_.threads() > 1) {
      // Horizontal parallelism near the root: each chunk bins into its own copy, then merge.
      const std::size_t chunks = (end - begin + binning_chunk - 1) / binning_chunk;
      std::vector<Bin> partial(chunks * 3 * k);
      tasks_.parallel_for(end - begin, binning_chunk, [&](std::size_t b, std::size_t e) {
        bin_refs(refs_, begin + b, begin + e, centroids, k, &partial[b / binning_chunk * 3 * k]);
      });
      for (std::size_t c = 0; c < chunks; ++c)
        for (std::size_t i = 0; i < bins.size(); ++i) {
          const Bin& p = partial[c * 3 * k + i];
          bins[i].box.extend(p.box);
          bins[i].count += p.count;
        }
    } else {
      bin_refs(refs_, begin, end, centroids, k, bins.data());
    }
    ObjectSplit best = best_object_split(bins.data(), k, centroids);
    if (best.axis >= 0) best.cost = config_.costs.split(box.half_area(), best.cost);
    return best;
  }

  // The exact SAH split of a small node: its refs sorted by centroid on each axis (stable,
  // ties in their current order), every split between neighbours evaluated.
  // The plane of the result is the number of refs on the left in that axis' order.
  ObjectSplit find_sweep_split(std::size_t begin, std::size_t end, const Aabb& box,
                               const Aabb& centroids) {
    const auto n = static_cast<std::uint32_t>(end - begin);
    std::vector<std::uint32_t>& order = sweep_order();
    if (n == 2) return find_pair_split(begin, box, centroids, order);
    thread_local std::vector<Box4> boxes;
    thread_local std::vector<Float4> keys;
    thread_local std::vector<float> right_area;
    order.resize(3 * std::size_t(n));
    boxes.resize(n), keys.resize(n), right_area.resize(n);
    // The node's boxes and centroids side by side, so the sorts read no PrimRef.
    for (std::uint32_t i = 0; i < n; ++i) {
      const PrimRef& r = refs_[begin + i];
      boxes[i].lo = ref_lo(r), boxes[i].hi = ref_hi(r), keys[i] = ref_centroid(r);
    }
    ObjectSplit best;
    for (int axis = 0; axis < 3; ++axis) {
      if (!(centroids.hi[axis] > centroids.lo[axis])) continue;
      std::uint32_t* o = order.data() + std::size_t(axis) * n;
      // Each ref straight to its place, the number of refs before it in a stable sort
      // (smaller, or equal and earlier): no branch on the keys, which an insertion sort
      // mispredicts at every step. The centroids are finite, so the places are distinct.
      for (std::uint32_t i = 0; i < n; ++i) {
        const float c = keys[i][axis];
        std::uint32_t place = 0;
        for (std::uint32_t j = 0; j < n; ++j)
          place += std::uint32_t(keys[j][axis] < c) | (std::uint32_t(keys[j][axis] == c) & std::uint32_t(j < i));
        o[place] = i;
      }
      Box4 acc = boxes[o[n - 1]];
      for (std::uint32_t j = n - 1; j >= 1; --j) {
        acc.extend(boxes[o[j]]);
        right_area[j] = filled_half_area(acc);
      }
      acc = boxes[o[0]];
      for (std::uint32_t j = 1; j < n; ++j) {
        acc.extend(boxes[o[j - 1]]);
        const float weight = SahCosts::split_weight(filled_half_area(acc), j, right_area[j], n - j);
        if (weight < best.cost) best = {axis, j, weight};
      }
    }
    if (best.axis >= 0) best.cost = config_.costs.split(box.half_area(), best.cost);
    return best;
  }

  // find_sweep_split's answer for two refs (a third of the nodes of typical scenes) without
  // its general loops: every axis gives the same split, so the first with a spread wins.
  ObjectSplit find_pair_split(std::size_t begin, const Aabb& box, const Aabb& centroids,
                              std::vector<std::uint32_t>& order) const {
    int axis = 0;
    while (axis < 3 && !(centroids.hi[axis] > centroids.lo[axis])) ++axis;
    if (axis == 3) return {};
    const PrimRef &a = refs_[begin], &b = refs_[begin + 1];
    const Box4 box_a{ref_lo(a), ref_hi(a)}, box_b{ref_lo(b), ref_hi(b)};
    const bool swap = a.centroid[axis] > b.centroid[axis];  // the insertion sort's test
    const float weight =
        SahCosts::split_weight(filled_half_area(swap ? box_b : box_a), 1,
                               filled_half_area(swap ? box_a : box_b), 1);
    if (!(weight < std::numeric_limits<float>::infinity())) return {};
    order.resize(6);
    order[2 * std::size_t(axis)] = swap ? 1 : 0;
    order[2 * std::size_t(axis) + 1] = swap ? 0 : 1;
    return {axis, 1, config_.costs.split(box.half_area(), weight)};
  }

  // Puts the refs of a sweep split in the order of its axis; the first split.plane go left.
  std::size_t partition_sorted(std::size_t begin, std::size_t end, const ObjectSplit& split,
                               Aabb& left_box, Aabb& left_centroids, Aabb& right_box,
                               Aabb& right_centroids) {
    const std::size_t n = end - begin;
    thread_local std::vector<PrimRef> sorted;
    sorted.resize(n);
    const std::uint32_t* o = sweep_order().data() + std::size_t(split.axis) * n;
    for (std::size_t i = 0; i < n; ++i) sorted[i] = refs_[begin + o[i]];
    std::copy(sorted.begin(), sorted.end(), refs_.begin() + std::ptrdiff_t(begin));
    const std::size_t mid = begin + split.plane;
    ref_bounds(refs_, begin, mid, left_box, left_centroids);
    ref_bounds(refs_, mid, end, right_box, right_centroids);
    return mid;
  }

  std::span<PrimRef> refs_;
  const BinnedSahConfig& config_;
  const InterruptCheck interrupt_{config_.interrupt, "build()", "bvh2.binned", double(refs_.size())};
  TaskGroup& tasks_;
  NodeArena& arena_;
};

}  // namespace

Bvh2 build_binned_sah(std::span<PrimRef> refs, const BinnedSahConfig& config, ThreadPool& pool) {
  if (refs.empty()) return {};
  NodeArena arena(refs.size());
  {
    TaskGroup tasks(pool, refs.size() >= parallel_subtree_threshold ? config.threads : 1);
    BinnedSahBuilder builder(refs, config, tasks, arena);
    Aabb box, centroids;
    ref_bounds(refs, 0, refs.size(), box, centroids);
    builder.build(0, 0, refs.size(), 1, box, centroids);
    builder.finish();
  }
  return to_depth_first(arena, refs);
}

}  // namespace hitscan
