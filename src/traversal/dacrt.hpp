// Divide-and-conquer ray tracing (Mora 2011, "Naive Ray-Tracing: A Divide-And-Conquer
// Approach"): no stored tree. A batch of rays and the triangles are split together. A cell's
// triangles are cut by an axis-aligned plane chosen by a cheap SAH over a few candidates; each
// half keeps the triangles whose boxes reach it and the rays that cross its (tightened) box;
// the halves are visited front to back for each group of rays that share the direction sign
// on the split axis; and where rays x triangles is small, every pair is tested. The ray index
// array and a {box, id} array of the triangles are partitioned in place: the only memory is
// one index per ray and 32 bytes per triangle, per batch.
//
// Ray sampling (Nabata, Iwasaki, Dobashi and Nishita 2013) replaces the SAH's area ratio, the
// probability that a ray crossing the cell crosses a half, by the fraction of a small sample
// of the cell's actual rays that reach it: better splits where rays are far from uniform
// (a camera inside a building, shadow rays towards one light).
//
// Correctness does not depend on the split choice. A hit point x on triangle T lies in the
// closed half of every cut that contains it, T's box reaches that half by the assignment rule
// below, and the child's box (the half clipped to its triangles' bounds) contains x; the robust
// slab test (geometry/aabb.hpp) then keeps the ray in that child unless it already holds a hit
// at or before the child's entry. So every ray meets its closest triangle in some leaf.
#pragma once

#include <algorithm>
#include <cstdint>
#include <limits>
#include <span>
#include <vector>

#include "geometry/aabb.hpp"
#include "traversal/hit_policy.hpp"

namespace hitscan {

struct DacrtConfig {
  /// A cell is intersected directly when rays x triangles is at most this (Mora's k).
  std::size_t leaf_pairs = 1024;
  /// ... or when it holds at most this many triangles.
  std::size_t leaf_triangles = 8;
  /// A cell with more triangles is split even where the SAH says intersecting directly is
  /// cheaper (it ignores that rays stop at hits).
  std::size_t max_direct = 64;
  /// Candidate planes for the split, evenly spaced across the cell's longest axis.
  int candidates = 8;
  /// Choose splits by ray sampling instead of surface areas.
  bool ray_sampling = false;
  /// Rays sampled per cell by ray sampling (all of them when the cell has fewer).
  std::size_t samples = 32;
  /// Cells deeper than this are intersected directly.
  int max_depth = 64;
  /// Levels in a row at which a child may keep all its parent's triangles.
  int max_stalls = 3;
  /// SAH constants: a split pays traversal_cost per ray and child for the box tests.
  float traversal_cost = 1.0f, intersection_cost = 1.0f;
};

/// A triangle as the recursion moves it around: its box beside its id, so that the passes
/// over a cell's triangles read one contiguous array (32 bytes, two per cache line).
struct DacrtRef {
  Aabb box;
  std::uint32_t id;
  std::uint32_t pad_ = 0;
};
static_assert(sizeof(DacrtRef) == 32);

/// One ray of the batch being traced: its query state and both per-ray test set-ups.
struct DacrtRay {
  RayQuery q;
  WatertightRay wr;
  BoxRay br;
};

namespace dacrt_detail {

/// Which side(s) of the plane `split` on `axis` a triangle box goes to. Left: it reaches
/// below the plane, or lies entirely at or below it (a box flat in the plane goes left only).
/// Right: it reaches above the plane. Every point of the box is in a closed half it goes to.
HITSCAN_INLINE bool goes_left(const Aabb& b, int axis, float split) {
  return b.lo[axis] < split || b.hi[axis] <= split;
}
HITSCAN_INLINE bool goes_right(const Aabb& b, int axis, float split) {
  return b.hi[axis] > split;
}

struct Split {
  int axis = -1;  // -1: no split pays off, intersect the cell directly
  float plane = 0.0f;
};

}  // namespace dacrt_detail

/// Traces one batch of rays against triangles `tris` (the mesh's, in id order) through the
/// recursion; `refs` are the triangles to consider (the non-degenerate ones) and `bounds`
/// their union. Rays and counters are read and written in place.
template <typename Policy, typename Counters>
class DacrtTracer {
 public:
  DacrtTracer(std::span<const Triangle> tris, const DacrtConfig& config, std::span<DacrtRay> rays,
              std::span<Counters> counters)
      : tris_(tris), config_(config), rays_(rays), counters_(counters) {}

  void trace(std::span<const DacrtRef> refs, const Aabb& bounds) {
    refs_.assign(refs.begin(), refs.end());
    ray_ids_.resize(rays_.size());
    std::uint32_t n = 0;
    for (std::uint32_t i = 0; i < rays_.size(); ++i) {
      RayQuery& q = rays_[i].q;
      q.slack = box_slack(q.org, q.dir, bounds);
      if (enters(i, bounds)) ray_ids_[n++] = i;
    }
    cell(bounds, 0, n, 0, static_cast<std::uint32_t>(refs_.size()), 0, 0);
  }

 private:
  using Split = dacrt_detail::Split;

  /// Box test of ray i against a cell, counted; a ray done (any hit found) enters nothing.
  HITSCAN_INLINE bool enters(std::uint32_t i, const Aabb& box) {
    DacrtRay& r = rays_[i];
    if constexpr (Policy::stop_at_first_hit)
      if (r.q.found()) return false;
    counters_[i].box();
    float t_near;
    if (!intersect_box(r.br, box, r.q.box_tmin(), r.q.box_tmax(), t_near)) return false;
    counters_[i].node();
    return true;
  }

  void cell(const Aabb& box, std::uint32_t r0, std::uint32_t r1, std::uint32_t t0,
            std::uint32_t t1, int depth, int stalls) {
    const std::size_t nr = r1 - r0, nt = t1 - t0;
    if (nr == 0 || nt == 0) return;
    if (nr * nt <= config_.leaf_pairs || nt <= config_.leaf_triangles ||
        depth >= config_.max_depth)
      return leaf(r0, r1, t0, t1);
    const Split s = choose_split(box, r0, r1, t0, t1);
    if (s.axis < 0) return leaf(r0, r1, t0, t1);
    // Rays going up the axis meet the lower half first, the others the upper half first;
    // each group sees the near half before the far one, and the far halves are shared.
    child(box, s, true, Group::ascending, r0, r1, t0, t1, depth, stalls);
    child(box, s, false, Group::all, r0, r1, t0, t1, depth, stalls);
    child(box, s, true, Group::descending, r0, r1, t0, t1, depth, stalls);
  }

  enum class Group { all, ascending, descending };

  /// Visits one half of the split with the rays of `group` that cross it.
  void child(const Aabb& box, Split s, bool left, Group group, std::uint32_t r0, std::uint32_t r1,
             std::uint32_t t0, std::uint32_t t1, int depth, int stalls) {
    if (group != Group::all && !has_ray(group, s.axis, r0, r1)) return;
    // Its triangles first, and their bounds: the child's box is the half clipped to them.
    Aabb bounds;
    DacrtRef* ref = refs_.data();
    std::uint32_t mid = t0;
    for (std::uint32_t k = t0; k < t1; ++k) {
      const Aabb& b = ref[k].box;
      if (left ? dacrt_detail::goes_left(b, s.axis, s.plane)
               : dacrt_detail::goes_right(b, s.axis, s.plane)) {
        bounds.extend(b);
        std::swap(ref[k], ref[mid++]);
      }
    }
    if (mid == t0) return;
    Aabb halves[2];
    split_cell(box, s.axis, s.plane, halves[0], halves[1]);
    const Aabb& half = halves[left ? 0 : 1];
    const Aabb child_box{max(bounds.lo, half.lo), min(bounds.hi, half.hi)};

    std::uint32_t* ray = ray_ids_.data();
    std::uint32_t ray_mid = r0;
    for (std::uint32_t k = r0; k < r1; ++k) {
      const std::uint32_t i = ray[k];
      if (group != Group::all &&
          rays_[i].br.negative[s.axis] != (group == Group::descending))
        continue;
      if (enters(i, child_box)) std::swap(ray[k], ray[ray_mid++]);
    }
    // A child may hold all its parent's triangles (the other half only cut off empty space),
    // but not for more than max_stalls levels in a row: where triangles touch the plane from
    // both sides (a shared edge lying in it), every split around the plane would keep them
    // all, ever closer to it, and rays running along the edge would enter both halves at
    // every level, an exponential recursion. (The same guard as pbrt's kd-tree "bad refines".)
    const int child_stalls = mid - t0 == t1 - t0 ? stalls + 1 : 0;
    if (child_stalls > config_.max_stalls) return leaf(r0, ray_mid, t0, mid);
    cell(child_box, r0, ray_mid, t0, mid, depth + 1, child_stalls);
  }

  bool has_ray(Group group, int axis, std::uint32_t r0, std::uint32_t r1) const {
    for (std::uint32_t k = r0; k < r1; ++k)
      if (rays_[ray_ids_[k]].br.negative[axis] == (group == Group::descending)) return true;
    return false;
  }

  void leaf(std::uint32_t r0, std::uint32_t r1, std::uint32_t t0, std::uint32_t t1) {
    for (std::uint32_t k = r0; k < r1; ++k) {
      const std::uint32_t i = ray_ids_[k];
      DacrtRay& r = rays_[i];
      if constexpr (Policy::stop_at_first_hit)
        if (r.q.found()) continue;
      with_dominant_axis(r.wr, [&]<int KZ>() {
        for (std::uint32_t j = t0; j < t1; ++j) {
          const std::uint32_t id = refs_[j].id;
          if (test_triangle<Policy, KZ>(r.wr, tris_[id], id, r.q, counters_[i])) return;
        }
      });
    }
  }

  /// The cheapest of `candidates` evenly spaced planes across the cell's longest axis, by the
  /// SAH: the probability that a ray of the cell reaches each half (area ratio, or the sampled
  /// fraction) times the triangles there, plus a box test per half. One axis rather than
  /// three: the split pass costs a third and the splits lose little (measured:
  /// docs/results/README.md, DACRT, "One split axis"). Triangle counts are binned from their
  /// boxes' ends; the exact assignment is made later, by the same rule, when the halves are
  /// visited.
  Split choose_split(const Aabb& box, std::uint32_t r0, std::uint32_t r1, std::uint32_t t0,
                     std::uint32_t t1) {
    constexpr int max_candidates = 32;
    const int n = std::min(config_.candidates, max_candidates);
    const Vec3f extent = box.extent();
    const int axis = largest_axis(extent);
    if (!(extent[axis] > 0.0f)) return {};  // a point: nothing to split
    const float area = box.half_area();
    // Sampled rays: the range of coordinates along the axis of their segment inside the cell.
    float sample_lo[64], sample_hi[64];
    std::size_t sample_count = 0;
    if (config_.ray_sampling) {
      const std::size_t nr = r1 - r0;
      const std::size_t want = std::min<std::size_t>({config_.samples, nr, 64});
      for (std::size_t s = 0; s < want; ++s) {
        const DacrtRay& r = rays_[ray_ids_[r0 + s * nr / want]];
        float t_near, t_far;
        if (!intersect_box(r.br, box, r.q.box_tmin(), r.q.box_tmax(), t_near, t_far)) continue;
        const float a = r.q.org[axis] + r.q.dir[axis] * t_near;
        const float b = r.q.org[axis] + r.q.dir[axis] * t_far;
        sample_lo[sample_count] = std::min(a, b), sample_hi[sample_count++] = std::max(a, b);
      }
      if (sample_count == 0) return {};
    } else if (!(area > 0.0f)) {
      return {};
    }

    // starts[b] / ends[b]: boxes whose low / high end has b planes at or below it.
    const float lo = box.lo[axis], step = extent[axis] / float(n + 1), inv_step = 1.0f / step;
    std::uint32_t starts[max_candidates + 1] = {}, ends[max_candidates + 1] = {};
    for (std::uint32_t k = t0; k < t1; ++k) {
      const Aabb& b = refs_[k].box;
      starts[plane_index(b.lo[axis], lo, inv_step, n)]++;
      ends[plane_index(b.hi[axis], lo, inv_step, n)]++;
    }
    // The cost of intersecting directly, which a split must beat; but above max_direct
    // triangles the cell is split anyway. The SAH counts every ray as crossing all of both
    // halves it reaches: it cannot see rays stop at a hit in the near half, and where the
    // sample says every ray crosses both halves (shadow rays converging on a light) no split
    // would ever beat it, leaving leaves of thousands of triangles.
    float best_cost = t1 - t0 > config_.max_direct
                          ? std::numeric_limits<float>::infinity()
                          : config_.intersection_cost * float(t1 - t0);
    Split best;
    std::uint32_t left = 0, right = t1 - t0;
    for (int j = 0; j < n; ++j) {
      left += starts[j];  // boxes starting below plane j
      right -= ends[j];   // boxes ending above plane j
      const float plane = lo + step * float(j + 1);
      float p_left, p_right;
      if (sample_count) {
        std::size_t l = 0, r = 0;
        for (std::size_t s = 0; s < sample_count; ++s)
          l += sample_lo[s] <= plane, r += sample_hi[s] >= plane;
        p_left = float(l) / float(sample_count), p_right = float(r) / float(sample_count);
      } else {
        Aabb lo_half, hi_half;
        split_cell(box, axis, plane, lo_half, hi_half);
        p_left = lo_half.half_area() / area, p_right = hi_half.half_area() / area;
      }
      const float tests = p_left * float(left) + p_right * float(right);
      const float cost =
          config_.traversal_cost * (p_left + p_right) + config_.intersection_cost * tests;
      if (cost < best_cost) best_cost = cost, best = {axis, plane};
    }
    return best;
  }

  /// Number of candidate planes lo + step * (j + 1), j < n, at or below x (approximately:
  /// only the split's cost estimate uses it).
  static HITSCAN_INLINE std::size_t plane_index(float x, float lo, float inv_step, int n) {
    const float f = (x - lo) * inv_step;
    return f <= 0.0f ? 0 : std::min<std::size_t>(std::size_t(f), std::size_t(n));
  }

  std::span<const Triangle> tris_;
  const DacrtConfig& config_;
  std::span<DacrtRay> rays_;
  std::span<Counters> counters_;
  std::vector<DacrtRef> refs_;
  std::vector<std::uint32_t> ray_ids_;
};

}  // namespace hitscan
