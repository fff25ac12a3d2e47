// SBVH (Stich, Friedrich and Dietrich 2009). At each node the best binned object split is
// found first; where its two children overlap by more than alpha times the root's area,
// spatial splits are evaluated too: equal-width bins over the node's box on each axis, every
// reference chopped into the bins it straddles by clipping its triangle (not its box), and
// entry/exit counts giving each plane's left and right reference counts. The SAH picks the
// cheapest of leaf, object split and spatial split. Performing a spatial split, each reference
// straddling the plane is either cut in two or moved whole to one side ("unsplitting"),
// whichever costs less.
//
// Memory budget: the reference array has room for reference_budget x the triangles. A node
// owns its references plus a spare range behind them, which a spatial split consumes and
// which is shared between the two children in proportion to their reference counts, so the
// build is deterministic and parallel subtrees never contend for the budget.
#include "builders/spatial_split.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>

#include "builders/binning.hpp"
#include "builders/top_down.hpp"
#include "parallel/interrupt.hpp"

namespace hitscan {

namespace {

HITSCAN_INLINE Aabb intersect(const Aabb& a, const Aabb& b) {
  Aabb r{max(a.lo, b.lo), min(a.hi, b.hi)};
  return r.empty() ? Aabb{} : r;
}

// The crossing point of edge ab (a[axis] < pos < b[axis], or the reverse) with the plane,
// added to box. The point is rounded: its other two coordinates are padded by a few ulps of
// the edge's magnitude so that boxes built from crossings never shrink below the true
// triangle, which would let a ray through a cut slip between its two sides.
HITSCAN_INLINE void add_crossing(Vec3f a, Vec3f b, int axis, float pos, Aabb& box) {
  Vec3f p = a + (b - a) * ((pos - a[axis]) / (b[axis] - a[axis]));
  p[axis] = pos;
  Vec3f pad{(std::abs(a.x) + std::abs(b.x)) * 0x1p-21f, (std::abs(a.y) + std::abs(b.y)) * 0x1p-21f,
            (std::abs(a.z) + std::abs(b.z)) * 0x1p-21f};
  pad[axis] = 0.0f;
  box.extend(p - pad), box.extend(p + pad);
}

}  // namespace

void split_triangle_box(const Triangle& tri, const Aabb& box, int axis, float pos, Aabb& left,
                        Aabb& right) {
  left = right = Aabb{};
  if (box.empty()) return;
  if (std::isnan(tri.p0.x)) {  // degenerate (stored with NaN vertices): never hit, cut its box
    left = box, right = box;
    left.hi[axis] = std::min(box.hi[axis], pos);
    right.lo[axis] = std::max(box.lo[axis], pos);
    if (left.empty()) left = Aabb{};
    if (right.empty()) right = Aabb{};
    return;
  }
  const Vec3f v[3] = {tri.p0, tri.p1, tri.p2};
  for (int i = 0; i < 3; ++i) {
    const Vec3f a = v[i], b = v[(i + 1) % 3];
    const float pa = a[axis], pb = b[axis];
    if (pa <= pos) left.extend(a);
    if (pa >= pos) right.extend(a);
    if ((pa < pos && pb > pos) || (pa > pos && pb < pos)) {
      add_crossing(a, b, axis, pos, left);
      add_crossing(a, b, axis, pos, right);
    }
  }
  left = intersect(left, box);
  right = intersect(right, box);
}

namespace {

/// Adds the parts of a reference in bins [first, last] (planes plane(first + 1) ..
/// plane(last) cut it) to the bins' boxes. Each plane's crossing with the triangle is found
/// once, for the two bins it bounds: the part in a bin is bounded by the crossings of its two
/// planes and the triangle's vertices between them, clipped to the reference's box.
template <typename Plane, typename AddToBin>
void bin_reference(const Triangle& tri, const Aabb& box, int axis, std::uint32_t first,
                   std::uint32_t last, Plane plane, AddToBin add) {
  if (std::isnan(tri.p0.x)) {  // degenerate: no geometry to cut, cut its box
    for (std::uint32_t b = first; b <= last; ++b) {
      Aabb piece = box;
      if (b > first) piece.lo[axis] = plane(b);
      if (b < last) piece.hi[axis] = plane(b + 1);
      add(b, piece);
    }
    return;
  }
  Vec3f v[3] = {tri.p0, tri.p1, tri.p2};  // sorted by the axis coordinate
  if (v[1][axis] < v[0][axis]) std::swap(v[0], v[1]);
  if (v[2][axis] < v[1][axis]) std::swap(v[1], v[2]);
  if (v[1][axis] < v[0][axis]) std::swap(v[0], v[1]);
  // The planes strictly inside the reference's box lie strictly inside the triangle's range.
  const auto crossing = [&](float pos) {
    Aabb c;
    add_crossing(v[0], v[2], axis, pos, c);
    if (pos < v[1][axis]) add_crossing(v[0], v[1], axis, pos, c);
    else if (pos > v[1][axis]) add_crossing(v[1], v[2], axis, pos, c);
    else c.extend(v[1]);
    return c;
  };
  float lower = -std::numeric_limits<float>::infinity();
  Aabb lower_crossing;
  for (std::uint32_t b = first; b <= last; ++b) {
    const float upper = b < last ? plane(b + 1) : std::numeric_limits<float>::infinity();
    const Aabb upper_crossing = b < last ? crossing(upper) : Aabb{};
    Aabb piece = lower_crossing;
    piece.extend(upper_crossing);
    for (const Vec3f& p : v)
      if (lower <= p[axis] && p[axis] <= upper) piece.extend(p);
    add(b, intersect(piece, box));
    lower = upper, lower_crossing = upper_crossing;
  }
}

/// Below this depth no spatial split is tried (the reference implementation's limit): deep
/// nodes are small, and cutting there buys little for the references it adds.
constexpr std::size_t max_spatial_depth = 48;

struct SpatialBin {
  Box4 box;
  std::uint32_t entries = 0, exits = 0;
};

struct SpatialSplit {
  int axis = -1;
  float pos = 0.0f;
  float cost = std::numeric_limits<float>::infinity();  // SAH weight during the search
};

class SpatialSplitBuilder {
 public:
  SpatialSplitBuilder(std::vector<PrimRef>& refs, std::span<const Triangle> tris,
                      const SpatialSplitConfig& config, ThreadPool& pool, NodeArena& arena,
                      float root_area)
      : refs_(refs), tris_(tris), config_(config), pool_(pool), arena_(arena),
        min_overlap_(config.alpha * root_area) {}

  // The node owns refs [begin, begin + n) and may grow into [begin + n, cap_end).
  void build(std::uint32_t node, std::size_t begin, std::size_t n, std::size_t cap_end,
             std::size_t depth, const Aabb& box, const Aabb& centroids) {
    BuildNode& out = arena_[node];
    out.box = box;
    if (n <= config_.min_leaf_size) return make_leaf(out, begin, n);
    const std::size_t end = begin + n;
    if (n >= interrupt_node_size) interrupt_.check();
    const float area = box.half_area();

    // Near the kernels' stack limit, fall back to median splits, which bound the depth.
    const bool guard_depth = depth + median_depth(n) >= bvh2_max_depth;
    ObjectSplit object;
    Aabb object_left, object_right;
    if (!guard_depth) object = find_object_split(begin, end, centroids, object_left, object_right);
    const float object_cost =
        object.axis >= 0 ? config_.costs.split(area, object.cost) : object.cost;

    SpatialSplit spatial;
    const bool overlapping =
        object.axis < 0 || intersect(object_left, object_right).half_area() > min_overlap_;
    if (!guard_depth && depth <= max_spatial_depth && cap_end > end && overlapping && area > 0)
      spatial = find_spatial_split(begin, end, box);
    const float spatial_cost =
        spatial.axis >= 0 ? config_.costs.split(area, spatial.cost) : spatial.cost;

    if (n <= config_.max_leaf_size && !(std::min(object_cost, spatial_cost) < config_.costs.leaf(n)))
      return make_leaf(out, begin, n);

    std::size_t left_count = 0, right_count = 0;
    int axis = -1;
    Aabb left_box, left_centroids, right_box, right_centroids;
    if (spatial_cost < object_cost &&
        perform_spatial_split(begin, end, cap_end, spatial, left_count, right_count, left_box,
                              left_centroids, right_box, right_centroids)) {
      axis = spatial.axis;
    } else if (object.axis >= 0) {
      axis = object.axis;
      left_count = partition_object_split(refs_, begin, end, object, centroids,
                                          config_.bin_count, left_box, left_centroids,
                                          right_box, right_centroids) - begin;
      right_count = n - left_count;
    } else {  // identical centroids or depth guard: split the count in half
      axis = largest_axis(centroids.extent());
      left_count = partition_median(refs_, begin, end, axis, left_box, left_centroids,
                                    right_box, right_centroids) - begin;
      right_count = n - left_count;
    }
    HITSCAN_ASSERT(left_count > 0 && right_count > 0);

    // Share the spare room in proportion to the children's sizes; move the right references
    // behind the left child's share.
    const std::size_t total = left_count + right_count;
    const std::size_t spare = cap_end - begin - total;
    const std::size_t left_cap = begin + left_count + spare * left_count / total;
    std::copy_backward(refs_.begin() + std::ptrdiff_t(begin + left_count),
                       refs_.begin() + std::ptrdiff_t(begin + total),
                       refs_.begin() + std::ptrdiff_t(left_cap + right_count));

    const std::uint32_t left = arena_.allocate_pair();
    out.first = left;
    out.count = 0;
    out.axis = static_cast<std::uint8_t>(axis);
    interrupt_.credit_small_children(n, left_count, right_count);

    auto build_left = [&, left, begin, left_count, left_cap, depth] {
      build(left, begin, left_count, left_cap, depth + 1, left_box, left_centroids);
    };
    auto build_right = [&, left, left_cap, right_count, cap_end, depth] {
      build(left + 1, left_cap, right_count, cap_end, depth + 1, right_box, right_centroids);
    };
    constexpr std::size_t parallel_threshold = 4096;
    if (n >= parallel_threshold && config_.threads != 1) {
      std::vector<std::function<void()>> halves{build_left, build_right};
      pool_.run_all(halves, config_.threads);
    } else {
      build_left();
      build_right();
    }
  }

  /// The build is over: progress hears its end.
  void finish() const { interrupt_.finish(); }

 private:
  static void make_leaf(BuildNode& out, std::size_t begin, std::size_t n) {
    out.first = static_cast<std::uint32_t>(begin);
    out.count = static_cast<std::uint32_t>(n);
  }

  // The best binned object split, with its children's boxes (for the overlap test).
  ObjectSplit find_object_split(std::size_t begin, std::size_t end, const Aabb& centroids,
                                Aabb& left, Aabb& right) const {
    const std::uint32_t k = config_.bin_count;
    thread_local std::vector<Bin> bins;
    bins.assign(3 * k, Bin{});
    bin_refs(refs_, begin, end, centroids, k, bins.data());
    const ObjectSplit best = best_object_split(bins.data(), k, centroids);
    if (best.axis < 0) return best;
    Box4 l, r;
    const Bin* b = bins.data() + best.axis * k;
    for (std::uint32_t p = 0; p < k; ++p) (p < best.plane ? l : r).extend(b[p].box);
    left = l.aabb(), right = r.aabb();
    return best;
  }

  SpatialSplit find_spatial_split(std::size_t begin, std::size_t end, const Aabb& box) const {
    const std::uint32_t k = config_.spatial_bins;
    thread_local std::vector<SpatialBin> bins;
    thread_local std::vector<float> right_area;
    thread_local std::vector<std::uint32_t> right_count;
    right_area.resize(k);
    right_count.resize(k);
    SpatialSplit best;
    for (int axis = 0; axis < 3; ++axis) {
      const float lo = box.lo[axis], extent = box.hi[axis] - lo;
      if (!(extent > 0.0f)) continue;
      const float step = extent / static_cast<float>(k), inv = static_cast<float>(k) / extent;
      const auto bin_of = [&](float x) {
        const float f = (x - lo) * inv;
        return f > 0.0f ? std::min(k - 1, static_cast<std::uint32_t>(f)) : 0u;
      };
      bins.assign(k, SpatialBin{});
      for (std::size_t i = begin; i < end; ++i) {
        const PrimRef& r = refs_[i];
        const std::uint32_t first = bin_of(r.box.lo[axis]);
        const std::uint32_t last = std::max(first, bin_of(r.box.hi[axis]));
        ++bins[first].entries;
        ++bins[last].exits;
        if (first == last) {
          bins[first].box.extend(r.box);
          continue;
        }
        bin_reference(
            tris_[r.id], r.box, axis, first, last,
            [&](std::uint32_t j) { return lo + step * float(j); },
            [&](std::uint32_t b, const Aabb& piece) { bins[b].box.extend(piece); });
      }
      // Right side of plane j (between bins j - 1 and j): bins [j, k), counted by exits.
      Box4 acc;
      std::uint32_t count = 0;
      for (std::uint32_t j = k - 1; j >= 1; --j) {
        acc.extend(bins[j].box);
        count += bins[j].exits;
        right_area[j] = acc.half_area();
        right_count[j] = count;
      }
      acc = Box4{};
      count = 0;
      for (std::uint32_t j = 1; j < k; ++j) {
        acc.extend(bins[j - 1].box);
        count += bins[j - 1].entries;
        if (count == 0 || right_count[j] == 0) continue;
        const float weight =
            SahCosts::split_weight(acc.half_area(), count, right_area[j], right_count[j]);
        if (weight < best.cost) best = {axis, lo + step * float(j), weight};
      }
    }
    return best;
  }

  // Splits refs [begin, end) at the plane; the left refs end up at [begin, begin + left_count)
  // and the right ones right after them. Returns false (refs untouched) if a side is empty.
  bool perform_spatial_split(std::size_t begin, std::size_t end, std::size_t cap_end,
                             const SpatialSplit& split, std::size_t& left_count,
                             std::size_t& right_count, Aabb& left_box_out,
                             Aabb& left_centroids_out, Aabb& right_box_out,
                             Aabb& right_centroids_out) {
    const int axis = split.axis;
    const float pos = split.pos;
    thread_local std::vector<PrimRef> left, right;
    thread_local std::vector<std::uint32_t> straddling;
    left.clear(), right.clear(), straddling.clear();
    Aabb left_box, right_box;
    for (std::size_t i = begin; i < end; ++i) {
      const PrimRef& r = refs_[i];
      if (r.box.hi[axis] <= pos) left.push_back(r), left_box.extend(r.box);
      else if (r.box.lo[axis] >= pos) right.push_back(r), right_box.extend(r.box);
      else straddling.push_back(static_cast<std::uint32_t>(i));
    }
    std::size_t budget = cap_end - end;  // references this split may add
    for (const std::uint32_t i : straddling) {
      PrimRef r = refs_[i];
      Aabb l, rr;
      split_triangle_box(tris_[r.id], r.box, axis, pos, l, rr);
      const float nl = float(left.size()), nr = float(right.size());
      Aabb with_whole_left = left_box, with_whole_right = right_box;
      with_whole_left.extend(r.box), with_whole_right.extend(r.box);
      // Cost of moving the whole reference left or right (unsplitting) or cutting it.
      const float whole_left = with_whole_left.half_area() * (nl + 1) + right_box.half_area() * nr;
      const float whole_right = left_box.half_area() * nl + with_whole_right.half_area() * (nr + 1);
      if (!l.empty() && !rr.empty() && budget > 0) {
        Aabb cut_left = left_box, cut_right = right_box;
        cut_left.extend(l), cut_right.extend(rr);
        const float cut = cut_left.half_area() * (nl + 1) + cut_right.half_area() * (nr + 1);
        if (cut < whole_left && cut < whole_right) {
          --budget;
          left.push_back({l, l.centroid(), r.id}), left_box = cut_left;
          right.push_back({rr, rr.centroid(), r.id}), right_box = cut_right;
          continue;
        }
      }
      // Whole to one side; a side the triangle does not reach inside the box is never chosen.
      const bool go_left = rr.empty() || (!l.empty() && whole_left <= whole_right);
      if (go_left) {
        if (rr.empty() && !l.empty()) r.box = l, r.centroid = l.centroid();
        left.push_back(r), left_box.extend(r.box);
      } else {
        if (l.empty() && !rr.empty()) r.box = rr, r.centroid = rr.centroid();
        right.push_back(r), right_box.extend(r.box);
      }
    }
    if (left.empty() || right.empty()) return false;
    std::copy(left.begin(), left.end(), refs_.begin() + std::ptrdiff_t(begin));
    std::copy(right.begin(), right.end(), refs_.begin() + std::ptrdiff_t(begin + left.size()));
    left_count = left.size(), right_count = right.size();
    ref_bounds(refs_, begin, begin + left_count, left_box_out, left_centroids_out);
    ref_bounds(refs_, begin + left_count, begin + left_count + right_count, right_box_out,
               right_centroids_out);
    return true;
  }

  std::vector<PrimRef>& refs_;
  std::span<const Triangle> tris_;
  const SpatialSplitConfig& config_;
  // Credits references against the triangles: spatial splits add some, so the share done
  // nears 1 a little early.
  const InterruptCheck interrupt_{config_.interrupt, "build()", "bvh2.sbvh", double(tris_.size())};
  ThreadPool& pool_;
  NodeArena& arena_;
  float min_overlap_;
};

}  // namespace

Bvh2 build_spatial_split(std::vector<PrimRef>& refs, std::span<const Triangle> tris,
                         const SpatialSplitConfig& config, ThreadPool& pool) {
  if (refs.empty()) return {};
  const std::size_t n = refs.size();
  const double budget = std::max(1.0, double(config.reference_budget));
  const std::size_t capacity = std::min<std::size_t>(
      std::numeric_limits<std::uint32_t>::max() / 2, std::max(n, std::size_t(double(n) * budget)));
  Aabb box, centroids;
  ref_bounds(refs, 0, n, box, centroids);
  refs.resize(std::max(n, capacity));
  NodeArena arena(refs.size());
  SpatialSplitBuilder builder(refs, tris, config, pool, arena, box.half_area());
  builder.build(0, 0, n, refs.size(), 1, box, centroids);
  builder.finish();
  return to_depth_first(arena, refs);
}

}  // namespace hitscan
