// Binned SAH (Wald 2007, "On fast construction of SAH-based bounding volume hierarchies"):
// at each node the centroids fall into K equal bins per axis; one sweep over the bins' prefix
// and suffix boxes evaluates the K - 1 planes of each axis in O(K), and the primitives are
// partitioned in place by bin, so a level costs O(N) and the build O(N log N). Parallel over
// subtrees, and near the root also over the primitives of a node while binning.
#include "builders/binned_sah.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstring>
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
  float cost = std::numeric_limits<float>::infinity();  // SAH weight during the sweep
};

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
      // One instance per axis, so the centroid coordinate is read without a select.
      auto side = [&]<int A>() {
        return partition(begin, end,
                         [&](const PrimRef& r) { return map.bin(r.centroid[A]) < split.plane; },
                         left_box, left_centroids, right_box, right_centroids);
      };
      mid = split.axis == 0   ? side.template operator()<0>()
            : split.axis == 1 ? side.template operator()<1>()
                              : side.template operator()<2>();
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
      extend(box, refs_[i]);
      centroids.extend(refs_[i].centroid);
    }
    box_out = box.aabb(), centroids_out = centroids.aabb();
  }

 private:
  // The bin of a centroid along one axis; the same arithmetic for binning and partitioning.
  struct BinMapping {
    float lo, scale;
    std::uint32_t last;
    BinMapping(const Aabb& centroids, int axis, std::uint32_t bins)
        : lo(centroids.lo[axis]), last(bins - 1) {
      const float extent = centroids.hi[axis] - centroids.lo[axis];
      scale = extent > 0.0f ? static_cast<float>(bins) / extent : 0.0f;  // flat axis: one bin
    }
    /// The bin of a centroid coordinate along the mapping's axis.
    std::uint32_t bin(float c) const {
      const float x = (c - lo) * scale;
      if (!(x > 0.0f)) return 0;  // also NaN (0 * inf on a denormal extent)
      return x >= static_cast<float>(last) ? last : static_cast<std::uint32_t>(x);
    }
  };

  // A ref's box corners as 4-wide vectors, read straight from its bytes: lo is followed by
  // hi.x and hi by centroid.x, lanes that Box4 ignores.
  static HITSCAN_INLINE Float4 ref_lo(const PrimRef& r) {
    Float4 v;
    std::memcpy(&v, reinterpret_cast<const char*>(&r) + offsetof(PrimRef, box), sizeof v);
    return v;
  }
  static HITSCAN_INLINE Float4 ref_hi(const PrimRef& r) {
    Float4 v;
    std::memcpy(&v, reinterpret_cast<const char*>(&r) + offsetof(PrimRef, box) + sizeof(Vec3f),
                sizeof v);
    return v;
  }
  static HITSCAN_INLINE void extend(Box4& b, const PrimRef& r) {
    b.lo = min4(b.lo, ref_lo(r)), b.hi = max4(b.hi, ref_hi(r));
  }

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
        extend(left_box, refs_[i]);
        left_centroids.extend(refs_[i].centroid);
        ++i;
      }
      while (i < j && !is_left(refs_[j - 1])) {
        --j;
        extend(right_box, refs_[j]);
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
      const Float4 lo = ref_lo(r), hi = ref_hi(r);
      const std::uint32_t bx = maps[0].bin(r.centroid.x), by = maps[1].bin(r.centroid.y),
                          bz = maps[2].bin(r.centroid.z);
      Bin& x = bins[bx];
      Bin& y = bins[k + by];
      Bin& z = bins[2 * k + bz];
      x.box.lo = min4(x.box.lo, lo), x.box.hi = max4(x.box.hi, hi), ++x.count;
      y.box.lo = min4(y.box.lo, lo), y.box.hi = max4(y.box.hi, hi), ++y.count;
      z.box.lo = min4(z.box.lo, lo), z.box.hi = max4(z.box.hi, hi), ++z.count;
    }
  }

  Split find_split(std::size_t begin, std::size_t end, const Aabb& box,
                   const Aabb& centroids) const {
    const std::uint32_t k = config_.bin_count;
    // Scratch reused by every node a thread builds: no allocation per node.
    thread_local std::vector<Bin> bins;
    thread_local std::vector<float> right_area;
    thread_local std::vector<std::uint32_t> right_count, used;
    bins.assign(3 * k, Bin{});
    right_area.resize(k);
    right_count.resize(k);
    used.resize(k);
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
      // Only the non-empty bins matter: every plane in a run of empty bins makes the same
      // split, so the sweeps step over used bins only (small nodes have few), and the plane
      // chosen is the first of its run, as a sweep over every bin would choose.
      std::uint32_t m = 0;
      for (std::uint32_t p = 0; p < k; ++p)
        if (b[p].count) used[m++] = p;
      if (m < 2) continue;
      // Suffix sweep: the right side of the split before used bin j is used bins [j, m).
      Box4 acc;
      std::uint32_t count = 0;
      for (std::uint32_t j = m - 1; j >= 1; --j) {
        acc.extend(b[used[j]].box);
        count += b[used[j]].count;
        right_area[j] = acc.half_area();
        right_count[j] = count;
      }
      // Prefix sweep, evaluating each split.
      acc = Box4{};
      count = 0;
      for (std::uint32_t j = 1; j < m; ++j) {
        acc.extend(b[used[j - 1]].box);
        count += b[used[j - 1]].count;
        const float weight =
            SahCosts::split_weight(acc.half_area(), count, right_area[j], right_count[j]);
        if (weight < best.cost) best = {axis, used[j - 1] + 1, weight};
      }
    }
    if (best.axis >= 0) best.cost = config_.costs.split(area, best.cost);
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
