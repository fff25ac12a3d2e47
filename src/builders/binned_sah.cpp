// Binned SAH (Wald 2007, "On fast construction of SAH-based bounding volume hierarchies"):
// at each node the centroids fall into K equal bins per axis; one sweep over the bins' prefix
// and suffix boxes evaluates the K - 1 planes of each axis in O(K), and the primitives are
// partitioned in place by bin, so a level costs O(N) and the build O(N log N). Parallel over
// subtrees, and near the root also over the primitives of a node while binning.
#include "builders/binned_sah.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <vector>

#include "builders/top_down.hpp"
#include "geometry/box4.hpp"

namespace hitscan {

namespace {

struct Bin {
  Box4 box;
  std::uint32_t count = 0;
};

struct Split {
  int axis = -1;            // -1: no split found (all centroids in one bin on every axis)
  std::uint32_t plane = 0;  // left side = bins [0, plane)
  float cost = std::numeric_limits<float>::infinity();
};

// Largest depth a subtree of n primitives can add under a median split.
std::size_t median_depth(std::size_t n) {
  std::size_t d = 1;
  while ((std::size_t(1) << (d - 1)) < n) ++d;
  return d;
}

class BinnedSahBuilder {
 public:
  BinnedSahBuilder(std::span<PrimRef> refs, const BinnedSahConfig& config, ThreadPool& pool,
                   NodeArena& arena)
      : refs_(refs), config_(config), pool_(pool), arena_(arena) {}

  void build(std::uint32_t node, std::size_t begin, std::size_t end, std::size_t depth,
             const Aabb& box, const Aabb& centroids) {
    const std::size_t n = end - begin;
    BuildNode& out = arena_[node];
    out.box = box;
    if (n <= config_.min_leaf_size) return make_leaf(out, begin, n);

    // Near the kernels' stack limit, fall back to median splits, which bound the depth.
    const bool guard_depth = depth + median_depth(n) >= bvh2_max_depth;
    const Split split = guard_depth ? Split{} : find_split(begin, end, box, centroids);
    if (n <= config_.max_leaf_size && !(split.cost < config_.costs.leaf(n)))
      return make_leaf(out, begin, n);

    std::size_t mid;
    int axis = split.axis;
    Aabb left_box, left_centroids, right_box, right_centroids;
    if (split.axis >= 0) {
      const BinMapping map(centroids, split.axis, config_.bin_count);
      mid = partition(begin, end, [&](const PrimRef& r) { return map.bin(r.centroid) < split.plane; },
                      left_box, left_centroids, right_box, right_centroids);
    } else {  // identical centroids or depth guard: split the count in half
      axis = largest_axis(centroids.extent());
      mid = begin + n / 2;
      std::nth_element(refs_.begin() + begin, refs_.begin() + mid, refs_.begin() + end,
                       [axis](const PrimRef& a, const PrimRef& b) {
                         return a.centroid[axis] < b.centroid[axis] ||
                                (a.centroid[axis] == b.centroid[axis] && a.id < b.id);
                       });
      bounds(begin, mid, left_box, left_centroids);
      bounds(mid, end, right_box, right_centroids);
    }
    HITSCAN_ASSERT(mid > begin && mid < end);

    const std::uint32_t left = arena_.allocate_pair();
    out.first = left;
    out.count = 0;
    out.axis = static_cast<std::uint8_t>(axis);

    constexpr std::size_t parallel_threshold = 4096;
    if (n >= parallel_threshold && config_.threads != 1) {
      std::vector<std::function<void()>> halves{
          [&, left, begin, mid, depth] { build(left, begin, mid, depth + 1, left_box, left_centroids); },
          [&, left, mid, end, depth] { build(left + 1, mid, end, depth + 1, right_box, right_centroids); }};
      pool_.run_all(halves, config_.threads);
    } else {
      build(left, begin, mid, depth + 1, left_box, left_centroids);
      build(left + 1, mid, end, depth + 1, right_box, right_centroids);
    }
  }

  void bounds(std::size_t begin, std::size_t end, Aabb& box_out, Aabb& centroids_out) const {
    Box4 box, centroids;
    for (std::size_t i = begin; i < end; ++i) {
      box.extend(refs_[i].box);
      centroids.extend(refs_[i].centroid);
    }
    box_out = box.aabb(), centroids_out = centroids.aabb();
  }

 private:
  // The bin of a centroid along one axis; the same arithmetic for binning and partitioning.
  struct BinMapping {
    float lo, scale;
    int axis;
    std::uint32_t last;
    BinMapping(const Aabb& centroids, int axis_, std::uint32_t bins)
        : lo(centroids.lo[axis_]), axis(axis_), last(bins - 1) {
      const float extent = centroids.hi[axis_] - centroids.lo[axis_];
      scale = extent > 0.0f ? static_cast<float>(bins) / extent : 0.0f;  // flat axis: one bin
    }
    std::uint32_t bin(Vec3f c) const {
      const float x = (c[axis] - lo) * scale;
      if (!(x > 0.0f)) return 0;  // also NaN (0 * inf on a denormal extent)
      return x >= static_cast<float>(last) ? last : static_cast<std::uint32_t>(x);
    }
  };

  // Hoare partition of [begin, end) by `is_left` that accumulates each side's bounds as its
  // elements settle, so the children need no second pass. Returns the first right index.
  template <typename IsLeft>
  std::size_t partition(std::size_t begin, std::size_t end, IsLeft is_left, Aabb& left_box_out,
                        Aabb& left_centroids_out, Aabb& right_box_out,
                        Aabb& right_centroids_out) {
    Box4 left_box, left_centroids, right_box, right_centroids;
    std::size_t i = begin, j = end;
    for (;;) {
      while (i < j && is_left(refs_[i])) {
        left_box.extend(refs_[i].box);
        left_centroids.extend(refs_[i].centroid);
        ++i;
      }
      while (i < j && !is_left(refs_[j - 1])) {
        --j;
        right_box.extend(refs_[j].box);
        right_centroids.extend(refs_[j].centroid);
      }
      if (i >= j) break;
      std::swap(refs_[i], refs_[j - 1]);
    }
    left_box_out = left_box.aabb(), left_centroids_out = left_centroids.aabb();
    right_box_out = right_box.aabb(), right_centroids_out = right_centroids.aabb();
    return i;
  }

  static void make_leaf(BuildNode& out, std::size_t begin, std::size_t n) {
    out.first = static_cast<std::uint32_t>(begin);
    out.count = static_cast<std::uint32_t>(n);
  }

  void bin_range(std::size_t begin, std::size_t end, const Aabb& centroids, Bin* bins) const {
    const std::uint32_t k = config_.bin_count;
    const BinMapping maps[3] = {{centroids, 0, k}, {centroids, 1, k}, {centroids, 2, k}};
    for (std::size_t i = begin; i < end; ++i) {
      const PrimRef& r = refs_[i];
      for (int axis = 0; axis < 3; ++axis) {  // an axis of zero extent is skipped by the sweep
        Bin& bin = bins[axis * k + maps[axis].bin(r.centroid)];
        bin.box.extend(r.box);
        ++bin.count;
      }
    }
  }

  Split find_split(std::size_t begin, std::size_t end, const Aabb& box,
                   const Aabb& centroids) const {
    const std::uint32_t k = config_.bin_count;
    // Scratch reused by every node a thread builds: no allocation per node.
    thread_local std::vector<Bin> bins;
    thread_local std::vector<float> right_area;
    thread_local std::vector<std::uint32_t> right_count;
    bins.assign(3 * k, Bin{});
    right_area.resize(k);
    right_count.resize(k);
    constexpr std::size_t parallel_threshold = 1 << 16;
    if (end - begin >= parallel_threshold && config_.threads != 1) {
      // Horizontal parallelism near the root: each chunk bins into its own copy, then merge.
      const std::size_t chunk = parallel_threshold / 4;
      const std::size_t chunks = (end - begin + chunk - 1) / chunk;
      std::vector<std::vector<Bin>> partial(chunks, std::vector<Bin>(3 * k));
      pool_.parallel_for(chunks, 1, config_.threads, [&](std::size_t c0, std::size_t c1) {
        for (std::size_t c = c0; c < c1; ++c)
          bin_range(begin + c * chunk, std::min(end, begin + (c + 1) * chunk), centroids,
                    partial[c].data());
      });
      for (const auto& p : partial)
        for (std::size_t i = 0; i < bins.size(); ++i) {
          bins[i].box.extend(p[i].box);
          bins[i].count += p[i].count;
        }
    } else {
      bin_range(begin, end, centroids, bins.data());
    }

    Split best;
    const float area = box.half_area();
    for (int axis = 0; axis < 3; ++axis) {
      if (!(centroids.hi[axis] > centroids.lo[axis])) continue;
      const Bin* b = bins.data() + axis * k;
      // Suffix sweep: right side of plane p is bins [p, k).
      Box4 acc;
      std::uint32_t count = 0;
      for (std::uint32_t p = k - 1; p >= 1; --p) {
        acc.extend(b[p].box);
        count += b[p].count;
        right_area[p] = acc.half_area();
        right_count[p] = count;
      }
      // Prefix sweep, evaluating each plane.
      acc = Box4{};
      count = 0;
      for (std::uint32_t p = 1; p < k; ++p) {
        acc.extend(b[p - 1].box);
        count += b[p - 1].count;
        if (count == 0 || right_count[p] == 0) continue;
        const float cost =
            config_.costs.split(area, acc.half_area(), count, right_area[p], right_count[p]);
        if (cost < best.cost) best = {axis, p, cost};
      }
    }
    return best;
  }

  std::span<PrimRef> refs_;
  const BinnedSahConfig& config_;
  ThreadPool& pool_;
  NodeArena& arena_;
};

}  // namespace

Bvh2 build_binned_sah(std::span<PrimRef> refs, const BinnedSahConfig& config, ThreadPool& pool) {
  if (refs.empty()) return {};
  NodeArena arena(refs.size());
  BinnedSahBuilder builder(refs, config, pool, arena);
  Aabb box, centroids;
  builder.bounds(0, refs.size(), box, centroids);
  builder.build(0, 0, refs.size(), 1, box, centroids);
  return to_depth_first(arena, refs);
}

}  // namespace hitscan
