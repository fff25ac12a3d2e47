// Median-split BVH2 (the balanced construction): at every node, find the longest axis of the
// primitives' centroid box, put the half with the smaller centroids on the left (nth_element,
// O(n) per node, O(N log N) overall) and recurse until a node holds max_leaf_size or fewer.
// Because a node of n primitives always splits into n/2 and n - n/2, the size of every subtree
// is known in advance; each subtree therefore writes into its own precomputed range of the
// depth-first node array, and subtrees build in parallel with no synchronisation.
#include "builders/median.hpp"

#include <algorithm>
#include <map>

#include "parallel/interrupt.hpp"

namespace hitscan {

namespace {

class MedianBuilder {
 public:
  MedianBuilder(std::span<PrimRef> refs, const MedianConfig& config, ThreadPool& pool, Bvh2& bvh)
      : refs_(refs), config_(config), pool_(pool), bvh_(bvh) {
    count_nodes(refs.size());
    bvh_.nodes.resize(subtree_nodes_.at(refs.size()));
    bvh_.prim_ids.resize(refs.size());
  }

  void build(std::uint32_t node, std::size_t begin, std::size_t end) {
    Aabb box, centroids;
    for (std::size_t i = begin; i < end; ++i) {
      box.extend(refs_[i].box);
      centroids.extend(refs_[i].centroid);
    }
    Bvh2Node& n = bvh_.nodes[node];
    n.box = box;
    const std::size_t count = end - begin;
    if (count >= interrupt_node_size) interrupt_.check();
    if (count <= config_.max_leaf_size) {
      n.index = static_cast<std::uint32_t>(begin);
      n.count = static_cast<std::uint16_t>(count);
      for (std::size_t i = begin; i < end; ++i) bvh_.prim_ids[i] = refs_[i].id;
      return;
    }
    const int axis = largest_axis(centroids.extent());
    const std::size_t mid = begin + count / 2;
    // Ties broken by id, so the tree does not depend on the order nth_element leaves them in.
    std::nth_element(refs_.begin() + begin, refs_.begin() + mid, refs_.begin() + end,
                     [axis](const PrimRef& a, const PrimRef& b) {
                       const float ca = a.centroid[axis], cb = b.centroid[axis];
                       return ca < cb || (ca == cb && a.id < b.id);
                     });
    const std::uint32_t left = node + 1;
    const std::uint32_t right = left + static_cast<std::uint32_t>(subtree_nodes_.at(count / 2));
    n.index = right;
    n.count = 0;
    n.axis = static_cast<std::uint8_t>(axis);
    interrupt_.credit_small_children(count, mid - begin, end - mid);

    constexpr std::size_t parallel_threshold = 8192;
    if (count >= parallel_threshold && config_.threads != 1) {
      std::vector<std::function<void()>> halves{[=, this] { build(left, begin, mid); },
                                                [=, this] { build(right, mid, end); }};
      pool_.run_all(halves, config_.threads);
    } else {
      build(left, begin, mid);
      build(right, mid, end);
    }
  }

  /// The build is over: progress hears its end.
  void finish() const { interrupt_.finish(); }

 private:
  // Fills subtree_nodes_ for n and every size its subtrees can have (two per level).
  std::size_t count_nodes(std::size_t n) {
    if (auto it = subtree_nodes_.find(n); it != subtree_nodes_.end()) return it->second;
    const std::size_t nodes =
        n <= config_.max_leaf_size ? 1 : 1 + count_nodes(n / 2) + count_nodes(n - n / 2);
    subtree_nodes_[n] = nodes;
    return nodes;
  }

  std::span<PrimRef> refs_;
  const MedianConfig& config_;
  const InterruptCheck interrupt_{config_.interrupt, "build()", "bvh2.median", double(refs_.size())};
  ThreadPool& pool_;
  Bvh2& bvh_;
  std::map<std::size_t, std::size_t> subtree_nodes_;  // read-only once the build starts
};

}  // namespace

Bvh2 build_median(std::span<PrimRef> refs, const MedianConfig& config, ThreadPool& pool) {
  Bvh2 bvh;
  if (refs.empty()) return bvh;
  MedianBuilder builder(refs, config, pool, bvh);
  builder.build(0, 0, refs.size());
  builder.finish();
  return bvh;
}

}  // namespace hitscan
