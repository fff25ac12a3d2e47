// Full-sweep SAH (MacDonald and Booth 1990; the "sweep" builder of Wald, Boulos and Shirley
// 2007): the centroids are sorted once per axis; at each node a right-to-left sweep stores the
// suffix areas and a left-to-right sweep evaluates all n - 1 splits of each axis in O(n). The
// chosen split marks each primitive left or right, and the other two axes' orders are
// partitioned stably by that mark, so they stay sorted without sorting again.
#include "builders/sweep_sah.hpp"

#include <algorithm>
#include <functional>
#include <limits>
#include <numeric>
#include <vector>

#include "builders/top_down.hpp"
#include "parallel/interrupt.hpp"

namespace hitscan {

namespace {

class SweepSahBuilder {
 public:
  SweepSahBuilder(std::span<const PrimRef> refs, const SweepSahConfig& config, ThreadPool& pool,
                  NodeArena& arena)
      : refs_(refs), config_(config), pool_(pool), arena_(arena), right_area_(refs.size()),
        scratch_(refs.size()), left_side_(refs.size()) {
    std::vector<std::function<void()>> sorts;
    for (int axis = 0; axis < 3; ++axis) {
      sorts.push_back([this, axis] {
        auto& o = order_[axis];
        o.resize(refs_.size());
        std::iota(o.begin(), o.end(), 0u);
        std::sort(o.begin(), o.end(), [this, axis](std::uint32_t a, std::uint32_t b) {
          const float ca = refs_[a].centroid[axis], cb = refs_[b].centroid[axis];
          return ca < cb || (ca == cb && a < b);
        });
      });
    }
    pool_.run_all(sorts, config_.threads);
  }

  const std::vector<std::uint32_t>& final_order() const { return order_[0]; }
  void finish() const { interrupt_.finish(); }

  void build(std::uint32_t node, std::size_t begin, std::size_t end, std::size_t depth) {
    const std::size_t n = end - begin;
    if (n >= interrupt_node_size) interrupt_.check();
    BuildNode& out = arena_[node];
    out.box = Aabb{};
    for (std::size_t i = begin; i < end; ++i) out.box.extend(refs_[order_[0][i]].box);
    if (n <= config_.min_leaf_size) return make_leaf(out, begin, n);

    int axis = -1;
    std::size_t split = 0;
    float cost = std::numeric_limits<float>::infinity();
    if (depth + median_depth(n) < bvh2_max_depth) {
      find_split(begin, end, out.box.half_area(), axis, split, cost);
    }
    if (n <= config_.max_leaf_size && !(cost < config_.costs.leaf(n)))
      return make_leaf(out, begin, n);
    if (axis < 0) {  // depth guard: median of the axis with the widest centroid spread
      Aabb centroids;
      for (std::size_t i = begin; i < end; ++i) centroids.extend(refs_[order_[0][i]].centroid);
      axis = largest_axis(centroids.extent());
      split = n / 2;
    }

    // Mark the sides from the chosen axis' order, then partition the other two stably.
    const std::uint32_t* chosen = order_[axis].data() + begin;
    for (std::size_t i = 0; i < n; ++i) left_side_[chosen[i]] = i < split;
    for (int other = 0; other < 3; ++other) {
      if (other == axis) continue;
      std::uint32_t* o = order_[other].data() + begin;
      std::uint32_t* tmp = scratch_.data() + begin;
      std::size_t l = 0, r = split;
      for (std::size_t i = 0; i < n; ++i) (left_side_[o[i]] ? tmp[l++] : tmp[r++]) = o[i];
      std::copy(tmp, tmp + n, o);
    }

    const std::uint32_t left = arena_.allocate_pair();
    out.first = left;
    out.count = 0;
    out.axis = static_cast<std::uint8_t>(axis);
    const std::size_t mid = begin + split;
    interrupt_.credit_small_children(n, split, n - split);
    constexpr std::size_t parallel_threshold = 4096;
    if (n >= parallel_threshold && config_.threads != 1) {
      std::vector<std::function<void()>> halves{
          [=, this] { build(left, begin, mid, depth + 1); },
          [=, this] { build(left + 1, mid, end, depth + 1); }};
      pool_.run_all(halves, config_.threads);
    } else {
      build(left, begin, mid, depth + 1);
      build(left + 1, mid, end, depth + 1);
    }
  }

 private:
  static void make_leaf(BuildNode& out, std::size_t begin, std::size_t n) {
    out.first = static_cast<std::uint32_t>(begin);
    out.count = static_cast<std::uint32_t>(n);
  }

  // Best (axis, split index) of [begin, end): left = the first `split` in that axis' order.
  void find_split(std::size_t begin, std::size_t end, float area, int& best_axis,
                  std::size_t& best_split, float& best_cost) {  // best_cost: +inf on entry
    const std::size_t n = end - begin;
    float* right_area = right_area_.data() + begin;
    for (int axis = 0; axis < 3; ++axis) {
      const std::uint32_t* o = order_[axis].data() + begin;
      Aabb acc;
      for (std::size_t i = n - 1; i >= 1; --i) {  // right side of split i is [i, n)
        acc.extend(refs_[o[i]].box);
        right_area[i] = acc.half_area();
      }
      acc = Aabb{};
      for (std::size_t i = 1; i < n; ++i) {
        acc.extend(refs_[o[i - 1]].box);
        const float weight = SahCosts::split_weight(acc.half_area(), i, right_area[i], n - i);
        if (weight < best_cost) best_axis = axis, best_split = i, best_cost = weight;
      }
    }
    if (best_axis >= 0) best_cost = config_.costs.split(area, best_cost);
  }

  std::span<const PrimRef> refs_;
  const SweepSahConfig& config_;
  const InterruptCheck interrupt_{config_.interrupt, "build()", "bvh2.sweep", double(refs_.size())};
  ThreadPool& pool_;
  NodeArena& arena_;
  std::vector<std::uint32_t> order_[3];  // per axis: ref indices sorted by centroid
  std::vector<float> right_area_;        // sweep scratch; a node uses only its own range
  std::vector<std::uint32_t> scratch_;   // partition scratch, same rule
  std::vector<std::uint8_t> left_side_;  // by ref index; subtrees own disjoint refs
};

}  // namespace

Bvh2 build_sweep_sah(std::span<PrimRef> refs, const SweepSahConfig& config, ThreadPool& pool) {
  if (refs.empty()) return {};
  NodeArena arena(refs.size());
  std::vector<PrimRef> ordered;
  {
    SweepSahBuilder builder(refs, config, pool, arena);
    builder.build(0, 0, refs.size(), 1);
    builder.finish();
    ordered.reserve(refs.size());
    for (std::uint32_t i : builder.final_order()) ordered.push_back(refs[i]);
  }
  std::copy(ordered.begin(), ordered.end(), refs.begin());
  return to_depth_first(arena, refs);
}

}  // namespace hitscan
