// Binned object splits (Wald 2007), shared by the binned SAH and spatial-split builders:
// centroids fall into K equal bins per axis, one sweep over the bins' prefix and suffix boxes
// evaluates the K - 1 planes of each axis, and a partition moves each reference to its side
// while accumulating both sides' bounds.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>
#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif
#include <limits>
#include <span>
#include <utility>
#include <vector>

#include "builders/cost_model.hpp"
#include "builders/prim_ref.hpp"
#include "geometry/box4.hpp"

namespace hitscan {

struct Bin {
  Box4 box;
  std::uint32_t count = 0;
};

struct ObjectSplit {
  int axis = -1;            // -1: no split found (all centroids in one bin on every axis)
  std::uint32_t plane = 0;  // left side = bins [0, plane)
  float cost = std::numeric_limits<float>::infinity();  // SAH weight during the sweep
};

// The bins of one axis: a centroid coordinate c falls in bin clamp((c - lo) * scale, 0, last),
// truncated (NaN, from 0 * inf on a denormal extent, in bin 0).
struct BinMapping {
  float lo, scale;
  std::uint32_t last;
  BinMapping(const Aabb& centroids, int axis, std::uint32_t bins)
      : lo(centroids.lo[axis]), last(bins - 1) {
    const float extent = centroids.hi[axis] - centroids.lo[axis];
    scale = extent > 0.0f ? static_cast<float>(bins) / extent : 0.0f;  // flat axis: one bin
  }
};

// A ref's box corners as 4-wide vectors, read straight from its bytes: lo is followed by
// hi.x and hi by centroid.x, lanes that Box4 ignores.
HITSCAN_INLINE Float4 ref_lo(const PrimRef& r) {
  Float4 v;
  std::memcpy(&v, reinterpret_cast<const char*>(&r) + offsetof(PrimRef, box), sizeof v);
  return v;
}
HITSCAN_INLINE Float4 ref_hi(const PrimRef& r) {
  Float4 v;
  std::memcpy(&v, reinterpret_cast<const char*>(&r) + offsetof(PrimRef, box) + sizeof(Vec3f),
              sizeof v);
  return v;
}
HITSCAN_INLINE void extend(Box4& b, const PrimRef& r) {
  b.lo = min4(b.lo, ref_lo(r)), b.hi = max4(b.hi, ref_hi(r));
}

// A ref's centroid in lanes 0-2 (lane 3 is its id's bits, which Box4 and the mappings ignore).
HITSCAN_INLINE Float4 ref_centroid(const PrimRef& r) {
  Float4 v;
  std::memcpy(&v, reinterpret_cast<const char*>(&r) + offsetof(PrimRef, centroid), sizeof v);
  return v;
}
HITSCAN_INLINE void extend_centroid(Box4& b, const PrimRef& r) {
  const Float4 c = ref_centroid(r);
  b.lo = min4(b.lo, c), b.hi = max4(b.hi, c);
}

/// Half the surface area of a box known to hold something (a used bin, a run of refs): the
/// arithmetic of Aabb::half_area without its emptiness test and the copy into an Aabb.
HITSCAN_INLINE float filled_half_area(const Box4& b) {
  const Float4 e = b.hi - b.lo;
  return e[0] * e[1] + e[1] * e[2] + e[2] * e[0];
}

/// The box and centroid box of refs [begin, end).
inline void ref_bounds(std::span<const PrimRef> refs, std::size_t begin, std::size_t end,
                       Aabb& box_out, Aabb& centroids_out) {
  Box4 box, centroids;
  for (std::size_t i = begin; i < end; ++i) {
    extend(box, refs[i]);
    extend_centroid(centroids, refs[i]);
  }
  box_out = box.aabb(), centroids_out = centroids.aabb();
}

using Int4 = std::int32_t __attribute__((vector_size(16)));

/// The three mappings of a node in lanes 0-2, all axes in one pass of 4-wide arithmetic
/// (sub, mul, clamp, truncate: BinMapping's formula, lane by lane).
struct BinMapping3 {
  Float4 lo, scale, last;
  Int4 first;  // lane a: a * k, where axis a's bins start in the axis-major array
  BinMapping3(const Aabb& centroids, std::uint32_t bins) {
    const BinMapping m[3] = {{centroids, 0, bins}, {centroids, 1, bins}, {centroids, 2, bins}};
    lo = Float4{m[0].lo, m[1].lo, m[2].lo, 0.0f};
    scale = Float4{m[0].scale, m[1].scale, m[2].scale, 0.0f};
    const float l = static_cast<float>(bins - 1);
    last = Float4{l, l, l, l};
    const auto k = static_cast<std::int32_t>(bins);
    first = Int4{0, k, 2 * k, 0};
  }
  /// Byte offsets of the centroid's bin on each axis into the axis-major array of Bins.
  HITSCAN_INLINE Int4 offsets(Float4 c) const {
    // max first, as max4(NaN, 0) is 0: NaN lands in bin 0.
    const Float4 x = min4(max4((c - lo) * scale, Float4{}), last);
    const Int4 i = __builtin_convertvector(x, Int4) + first;
    static_assert(sizeof(Bin) == 48);
    return (i << 5) + (i << 4);
  }
};


HITSCAN_INLINE void add_to_bin(Bin* bins, std::uint32_t offset, Float4 lo, Float4 hi) {
  Bin& b = *reinterpret_cast<Bin*>(reinterpret_cast<char*>(bins) + offset);
  b.box.lo = min4(b.box.lo, lo), b.box.hi = max4(b.box.hi, hi), ++b.count;
}

/// Adds one ref to the 3 * k bins (axis-major) of `map`.
HITSCAN_INLINE void bin_ref(const PrimRef& r, const BinMapping3& map, Bin* bins) {
  const Float4 lo = ref_lo(r), hi = ref_hi(r);
  const Int4 o = map.offsets(ref_centroid(r));
  add_to_bin(bins, std::uint32_t(o[0]), lo, hi);
  add_to_bin(bins, std::uint32_t(o[1]), lo, hi);
  add_to_bin(bins, std::uint32_t(o[2]), lo, hi);
}

/// Refs from which bin_refs alternates between two sets of bins.
inline constexpr std::size_t two_bin_sets_from = 256;

/// bin_refs' loop for CPUs without AVX2 (and the reference for the AVX2 one).
inline void bin_refs_sse(std::span<const PrimRef> refs, std::size_t begin, std::size_t end,
                         const BinMapping3& map, Bin* bins, Bin* second) {
  std::size_t i = begin;
  if (second)
    for (; i + 1 < end; i += 2) {
      bin_ref(refs[i], map, bins);
      bin_ref(refs[i + 1], map, second);
    }
  for (; i < end; ++i) bin_ref(refs[i], map, bins);
}

#if defined(__x86_64__) || defined(__i386__)
// The AVX2 loop's steps: functions of their own, since a lambda would not inherit the target.
#define HITSCAN_AVX2 __attribute__((target("avx2"), always_inline)) inline
HITSCAN_AVX2 void negate_hi(Bin* set, std::size_t count) {
  for (std::size_t b = 0; set && b < count; ++b) set[b].box.hi = -set[b].box.hi;
}
HITSCAN_AVX2 void add_to_bin_avx2(Bin* set, std::uint32_t offset, __m256 corners) {
  float* b = reinterpret_cast<float*>(reinterpret_cast<char*>(set) + offset);
  _mm256_storeu_ps(b, _mm256_min_ps(_mm256_loadu_ps(b), corners));
  ++reinterpret_cast<Bin*>(b)->count;
}
HITSCAN_AVX2 void bin_ref_avx2(const PrimRef& r, const BinMapping3& map, Bin* set) {
  const Float4 lo = ref_lo(r), hi = -ref_hi(r);
  const __m256 corners = _mm256_set_m128(__m128(hi), __m128(lo));
  const Int4 o = map.offsets(ref_centroid(r));
  add_to_bin_avx2(set, std::uint32_t(o[0]), corners);
  add_to_bin_avx2(set, std::uint32_t(o[1]), corners);
  add_to_bin_avx2(set, std::uint32_t(o[2]), corners);
}
/// The same loop with each bin's corners as one 8-lane vector, [lo, -hi] while binning: one
/// min updates both, as max(h, x) = -min(-h, -x) exactly (the same result, signed zeros
/// too). The bins' hi corners are negated on the way in and back on the way out.
__attribute__((target("avx2"))) inline void bin_refs_avx2(std::span<const PrimRef> refs,
                                                          std::size_t begin, std::size_t end,
                                                          const BinMapping3& map, Bin* bins,
                                                          Bin* second, std::size_t count) {
  static_assert(offsetof(Bin, box) == 0 && sizeof(Box4) == 32);
  negate_hi(bins, count), negate_hi(second, count);
  std::size_t i = begin;
  if (second)
    for (; i + 1 < end; i += 2) bin_ref_avx2(refs[i], map, bins), bin_ref_avx2(refs[i + 1], map, second);
  for (; i < end; ++i) bin_ref_avx2(refs[i], map, bins);
  negate_hi(bins, count), negate_hi(second, count);
}
#undef HITSCAN_AVX2
#endif

/// Adds refs [begin, end) to the 3 * k bins (axis-major). Neighbouring refs often fall in the
/// same bins (a partitioned range is spatially sorted), and each update of a bin waits for
/// the previous one's store; so large ranges alternate between two sets of bins, merged at
/// the end (min, max and counts are exact in any order: the same bins either way).
inline void bin_refs(std::span<const PrimRef> refs, std::size_t begin, std::size_t end,
                     const Aabb& centroids, std::uint32_t k, Bin* bins) {
  const BinMapping3 map(centroids, k);
  const std::size_t count = 3 * std::size_t(k);
  thread_local std::vector<Bin> second_set;
  Bin* second = nullptr;
  if (end - begin >= two_bin_sets_from) {
    second_set.assign(count, Bin{});
    second = second_set.data();
  }
#if defined(__x86_64__) || defined(__i386__)
  static const bool avx2 = __builtin_cpu_supports("avx2");
  if (avx2) bin_refs_avx2(refs, begin, end, map, bins, second, count);
  else bin_refs_sse(refs, begin, end, map, bins, second);
#else
  bin_refs_sse(refs, begin, end, map, bins, second);
#endif
  if (second)
    for (std::size_t b = 0; b < count; ++b) {
      bins[b].box.extend(second[b].box);
      bins[b].count += second[b].count;
    }
}

/// The split of least SAH weight over filled bins (cost left as a weight: see SahCosts).
inline ObjectSplit best_object_split(const Bin* bins, std::uint32_t k, const Aabb& centroids) {
  // Scratch reused by every node a thread builds: no allocation per node.
  thread_local std::vector<float> right_area;
  thread_local std::vector<std::uint32_t> right_count, used;
  right_area.resize(k);
  right_count.resize(k);
  used.resize(k);
  ObjectSplit best;
  for (int axis = 0; axis < 3; ++axis) {
    if (!(centroids.hi[axis] > centroids.lo[axis])) continue;
    const Bin* b = bins + axis * k;
    // Only the non-empty bins matter: every plane in a run of empty bins makes the same
    // split, so the sweeps step over used bins only (small nodes have few), and the plane
    // chosen is the first of its run, as a sweep over every bin would choose.
    std::uint32_t m = 0;
    for (std::uint32_t p = 0; p < k; ++p) {  // branch-free: small nodes leave bins empty at random
      used[m] = p;
      m += b[p].count != 0;
    }
    if (m < 2) continue;
    // Suffix sweep: the right side of the split before used bin j is used bins [j, m).
    Box4 acc;
    std::uint32_t count = 0;
    for (std::uint32_t j = m - 1; j >= 1; --j) {
      acc.extend(b[used[j]].box);
      count += b[used[j]].count;
      right_area[j] = filled_half_area(acc);
      right_count[j] = count;
    }
    // Prefix sweep, evaluating each split.
    acc = Box4{};
    count = 0;
    for (std::uint32_t j = 1; j < m; ++j) {
      acc.extend(b[used[j - 1]].box);
      count += b[used[j - 1]].count;
      const float weight =
          SahCosts::split_weight(filled_half_area(acc), count, right_area[j], right_count[j]);
      if (weight < best.cost) best = {axis, used[j - 1] + 1, weight};
    }
  }
  return best;
}

/// Hoare partition of refs [begin, end) by `is_left` that accumulates each side's bounds as
/// its elements settle, so the children need no second pass. Returns the first right index.
template <typename IsLeft>
std::size_t partition_refs(std::span<PrimRef> refs, std::size_t begin, std::size_t end,
                           IsLeft is_left, Aabb& left_box_out, Aabb& left_centroids_out,
                           Aabb& right_box_out, Aabb& right_centroids_out) {
  Box4 left_box, left_centroids, right_box, right_centroids;
  std::size_t i = begin, j = end;
  for (;;) {
    while (i < j && is_left(refs[i])) {
      extend(left_box, refs[i]);
      extend_centroid(left_centroids, refs[i]);
      ++i;
    }
    while (i < j && !is_left(refs[j - 1])) {
      --j;
      extend(right_box, refs[j]);
      extend_centroid(right_centroids, refs[j]);
    }
    if (i >= j) break;
    std::swap(refs[i], refs[j - 1]);
  }
  left_box_out = left_box.aabb(), left_centroids_out = left_centroids.aabb();
  right_box_out = right_box.aabb(), right_centroids_out = right_centroids.aabb();
  return i;
}

/// Partitions refs [begin, end) by an object split found over `centroids` with k bins.
inline std::size_t partition_object_split(std::span<PrimRef> refs, std::size_t begin,
                                          std::size_t end, const ObjectSplit& split,
                                          const Aabb& centroids, std::uint32_t k, Aabb& left_box,
                                          Aabb& left_centroids, Aabb& right_box,
                                          Aabb& right_centroids) {
  const BinMapping map(centroids, split.axis, k);
  // map.bin(c) < plane without the clamps: for 1 <= plane <= last, truncating a positive x
  // stays below the integer plane exactly when x does, x <= 0 and NaN (bin 0) go left, and
  // x >= last (bin last) goes right, so the sides are those of the bins.
  HITSCAN_ASSERT(split.plane >= 1 && split.plane <= map.last);
  const float plane = static_cast<float>(split.plane);
  // One instance per axis, so the centroid coordinate is read without a select.
  auto side = [&]<int A>() {
    return partition_refs(
        refs, begin, end,
        [&](const PrimRef& r) { return !((r.centroid[A] - map.lo) * map.scale >= plane); },
        left_box, left_centroids, right_box, right_centroids);
  };
  return split.axis == 0   ? side.template operator()<0>()
         : split.axis == 1 ? side.template operator()<1>()
                           : side.template operator()<2>();
}

/// Splits refs [begin, end) in half by centroid along `axis` (ties by id): the fallback when
/// no plane separates the centroids, or when the depth must stay bounded.
inline std::size_t partition_median(std::span<PrimRef> refs, std::size_t begin, std::size_t end,
                                    int axis, Aabb& left_box, Aabb& left_centroids,
                                    Aabb& right_box, Aabb& right_centroids) {
  const std::size_t mid = begin + (end - begin) / 2;
  std::nth_element(refs.begin() + begin, refs.begin() + mid, refs.begin() + end,
                   [axis](const PrimRef& a, const PrimRef& b) {
                     return a.centroid[axis] < b.centroid[axis] ||
                            (a.centroid[axis] == b.centroid[axis] && a.id < b.id);
                   });
  ref_bounds(refs, begin, mid, left_box, left_centroids);
  ref_bounds(refs, mid, end, right_box, right_centroids);
  return mid;
}

}  // namespace hitscan
