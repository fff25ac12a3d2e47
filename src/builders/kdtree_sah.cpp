// SAH kd-tree after Wald and Havran 2006, the O(N log N) variant.
//
// Each axis has its own list of events (start, end, or planar for a triangle whose clipped box
// is flat on that axis), sorted once at the root by (position, type, triangle). A node sweeps
// each list once, counting the triangles left of, right of and in each plane, and prices every
// plane strictly inside its cell by the SAH (planar triangles on the cheaper side, the empty
// space bonus where a side is empty). Performing the split, the triangles are classified
// left-only, right-only or both from the split axis' events alone; each list is split stably
// into the left-only and right-only events, which keeps both sorted; only the straddling
// triangles get new events, from their boxes clipped to each child (split_triangle_box: the
// conservative clip of the SBVH builder, applied to the triangle's current clipped box, so
// its padded crossings never shrink a piece below the true triangle), and those few events
// are sorted and merged in. Every level is thus linear in its events: O(N log N) overall.
#include "builders/kdtree_sah.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "builders/spatial_split.hpp"
#include "hitscan/error.hpp"
#include "parallel/interrupt.hpp"

namespace hitscan {

namespace {

enum EventType : std::uint32_t { end_event = 0, planar_event = 1, start_event = 2 };

constexpr std::uint32_t tri_bits = 30;
constexpr std::uint32_t tri_mask = (1u << tri_bits) - 1;

/// 8 B: the position and (type << 30 | triangle), so that one integer comparison orders the
/// events at one position by type (end, planar, start, as the sweep reads them), then by id.
struct Event {
  float pos;
  std::uint32_t key;

  std::uint32_t tri() const { return key & tri_mask; }
  std::uint32_t type() const { return key >> tri_bits; }
};

HITSCAN_INLINE bool operator<(const Event& a, const Event& b) {
  return a.pos < b.pos || (a.pos == b.pos && a.key < b.key);
}

using Events = std::array<std::vector<Event>, 3>;

void add_events(const Aabb& box, std::uint32_t tri, Events& events) {
  for (int a = 0; a < 3; ++a) {
    if (box.lo[a] == box.hi[a]) {
      events[a].push_back({box.lo[a], (planar_event << tri_bits) | tri});
    } else {
      events[a].push_back({box.lo[a], (start_event << tri_bits) | tri});
      events[a].push_back({box.hi[a], (end_event << tri_bits) | tri});
    }
  }
}

enum Side : std::uint8_t { both, left_only, right_only };

struct Split {
  float cost = std::numeric_limits<float>::infinity();
  int axis = -1;
  float pos = 0;
  bool planar_left = true;
  std::size_t left_count = 0, right_count = 0;  // triangles on each side
};

class Builder {
 public:
  Builder(std::span<const Triangle> tris, std::span<const Aabb> boxes,
          const KdTreeSahConfig& config)
      : tris_(tris), boxes_(boxes), config_(config), side_(tris.size(), both),
        box_(tris.size()) {}

  KdTree run() {
    if (tris_.size() > tri_mask)
      too_large(std::to_string(tris_.size()) + " triangles; it holds at most 2^30 - 1");
    Events events;
    std::size_t count = 0;
    HITSCAN_ASSERT(boxes_.size() == tris_.size());
    for (std::size_t t = 0; t < tris_.size(); ++t) {
      // The root cell is the mesh's box, degenerate triangles included, as for the BVHs.
      tree_.bounds.extend(boxes_[t]);
      if (std::isnan(tris_[t].p0.x)) continue;  // degenerate: never hit, left out
      add_events(boxes_[t], std::uint32_t(t), events);
      ++count;
    }
    for (auto& list : events) {  // the only full sort
      interrupt_.check();
      std::sort(list.begin(), list.end());
    }
    root_volume_ = tree_.bounds.volume();
    max_depth_ = config_.max_depth != 0
                     ? config_.max_depth
                     : 8 + std::size_t(1.3 * std::log2(double(std::max<std::size_t>(count, 1))));
    max_depth_ = std::min(max_depth_, kdtree_max_depth);
    tree_.nodes.emplace_back();
    build(0, tree_.bounds, std::move(events), count, 1);
    interrupt_.finish();
    return std::move(tree_);
  }

 private:
  void build(std::uint32_t node, const Aabb& cell, Events events, std::size_t count,
             std::size_t depth) {
    if (count >= interrupt_node_size) interrupt_.check();
    const bool searched = count > config_.min_leaf_size && depth < max_depth_;
    const Split split = searched ? find_split(cell, events, count) : Split{};
    // Automatic termination: a leaf wherever no split is cheaper than testing every triangle,
    // unless the cell is over max_leaf_size and the split makes both sides smaller.
    const bool forced = config_.max_leaf_size != 0 && count > config_.max_leaf_size &&
                        std::max(split.left_count, split.right_count) < count;
    if (split.axis < 0 || !(forced || split.cost < config_.intersection_cost * float(count))) {
      if (count >= interrupt_node_size) credit(cell);
      make_leaf(node, events[0]);
      return;
    }
    Events left, right;
    std::size_t left_count = 0, right_count = 0;
    partition(split, events, left, right, left_count, right_count);
    events = {};  // release the parent's lists before descending

    if (tree_.nodes.size() + 1 > config_.max_indices)
      too_large("more than 2^30 nodes (at most 2^30 - 1: 30-bit node indices)");
    const auto children = static_cast<std::uint32_t>(tree_.nodes.size());
    tree_.nodes.emplace_back();
    tree_.nodes.emplace_back();
    tree_.nodes[node] = KdNode::inner(split.axis, split.pos, children);
    Aabb left_cell, right_cell;
    split_cell(cell, split.axis, split.pos, left_cell, right_cell);
    if (count >= interrupt_node_size) {  // the children no check will see again
      if (left_count < interrupt_node_size) credit(left_cell);
      if (right_count < interrupt_node_size) credit(right_cell);
    }
    build(children, left_cell, std::move(left), left_count, depth + 1);
    build(children + 1, right_cell, std::move(right), right_count, depth + 1);
  }

  // Release builds check the limits of the layout too: past them the tree would be corrupt.
  [[noreturn]] static void too_large(const std::string& what) {
    throw Error(ErrorCode::unsupported,
                "build(): kdtree.sah over this mesh needs " + what + "; use a BVH (bvh8)");
  }

  void make_leaf(std::uint32_t node, const std::vector<Event>& events) {
    const auto first = static_cast<std::uint32_t>(tree_.prim_ids.size());
    for (const Event& e : events)
      if (e.type() != end_event) tree_.prim_ids.push_back(e.tri());  // once per triangle
    if (tree_.prim_ids.size() > config_.max_indices)
      too_large("more than 2^30 triangle references (at most 2^30 - 1: 30-bit indices)");
    const auto count = static_cast<std::uint32_t>(tree_.prim_ids.size() - first);
    tree_.nodes[node] = KdNode::leaf(first, count);
  }

  /// The cheapest plane strictly inside the cell (a plane on the cell's face would leave one
  /// child equal to the parent); axes along which the cell is flat have none.
  Split find_split(const Aabb& cell, const Events& events, std::size_t count) const {
    Split best;
    const float area = cell.half_area();
    if (!(area > 0.0f)) return best;
    const float inv_area = 1.0f / area;
    const Vec3f extent = cell.extent();
    const float k_t = config_.traversal_cost, k_i = config_.intersection_cost;
    const auto cost = [&](float p_left, float p_right, std::size_t n_left, std::size_t n_right) {
      const float c = k_t + k_i * (p_left * float(n_left) + p_right * float(n_right));
      return n_left == 0 || n_right == 0 ? config_.empty_bonus * c : c;
    };
    for (int axis = 0; axis < 3; ++axis) {
      const float lo = cell.lo[axis], hi = cell.hi[axis];
      if (!(hi > lo)) continue;
      // A child's half area is w * (a + b) + a * b for its width w along the axis.
      const float a = extent[(axis + 1) % 3], b = extent[(axis + 2) % 3];
      const float side_sum = a + b, face = a * b;
      const std::vector<Event>& list = events[axis];
      std::size_t n_left = 0, n_right = count;
      for (std::size_t i = 0; i < list.size();) {
        const float pos = list[i].pos;
        std::size_t ends = 0, planars = 0, starts = 0;
        for (; i < list.size() && list[i].pos == pos && list[i].type() == end_event; ++i) ++ends;
        for (; i < list.size() && list[i].pos == pos && list[i].type() == planar_event; ++i)
          ++planars;
        for (; i < list.size() && list[i].pos == pos && list[i].type() == start_event; ++i)
          ++starts;
        n_right -= planars + ends;
        if (pos > lo && pos < hi) {
          const float p_left = ((pos - lo) * side_sum + face) * inv_area;
          const float p_right = ((hi - pos) * side_sum + face) * inv_area;
          const float planar_left = cost(p_left, p_right, n_left + planars, n_right);
          const float planar_right = cost(p_left, p_right, n_left, n_right + planars);
          const float c = std::min(planar_left, planar_right);
          if (c < best.cost) {
            const bool to_left = planar_left <= planar_right;
            best = {c, axis, pos, to_left, n_left + (to_left ? planars : 0),
                    n_right + (to_left ? 0 : planars)};
          }
        }
        n_left += starts + planars;
      }
    }
    return best;
  }

  void partition(const Split& split, Events& events, Events& left, Events& right,
                 std::size_t& left_count, std::size_t& right_count) {
    const int k = split.axis;
    const float p = split.pos;
    for (const Event& e : events[0])
      if (e.type() != end_event) side_[e.tri()] = both;
    for (const Event& e : events[k]) {
      const std::uint32_t type = e.type();
      if (type == end_event) {
        if (e.pos <= p) side_[e.tri()] = left_only;
      } else if (type == start_event) {
        if (e.pos >= p) side_[e.tri()] = right_only;
      } else if (e.pos < p || (e.pos == p && split.planar_left)) {
        side_[e.tri()] = left_only;
      } else {
        side_[e.tri()] = right_only;
      }
    }
    // The straddling triangles' boxes in this node, from their events.
    for (int a = 0; a < 3; ++a)
      for (const Event& e : events[a]) {
        const std::uint32_t t = e.tri();
        if (side_[t] != both) continue;
        if (e.type() != end_event) box_[t].lo[a] = e.pos;
        if (e.type() != start_event) box_[t].hi[a] = e.pos;
      }
    straddlers_.clear();
    left_count = right_count = 0;
    for (const Event& e : events[0]) {
      if (e.type() == end_event) continue;
      const Side s = Side(side_[e.tri()]);
      if (s == both) straddlers_.push_back(e.tri());
      else ++(s == left_only ? left_count : right_count);
    }
    // Stable splits keep both children's lists sorted.
    for (int a = 0; a < 3; ++a) {
      left[a].reserve(events[a].size());
      right[a].reserve(events[a].size());
      for (const Event& e : events[a]) {
        const std::uint8_t s = side_[e.tri()];
        if (s == left_only) left[a].push_back(e);
        else if (s == right_only) right[a].push_back(e);
      }
      std::vector<Event>().swap(events[a]);
    }
    Events new_left, new_right;
    for (const std::uint32_t t : straddlers_) {
      Aabb l, r;
      split_triangle_box(tris_[t], box_[t], k, p, l, r);
      // An empty piece means the triangle does not reach that child (the clip is conservative).
      if (!l.empty()) add_events(l, t, new_left), ++left_count;
      if (!r.empty()) add_events(r, t, new_right), ++right_count;
    }
    for (int a = 0; a < 3; ++a) {
      merge_in(new_left[a], left[a]);
      merge_in(new_right[a], right[a]);
    }
  }

  static void merge_in(std::vector<Event>& fresh, std::vector<Event>& list) {
    if (fresh.empty()) {
      list.shrink_to_fit();
      return;
    }
    std::sort(fresh.begin(), fresh.end());
    std::vector<Event> merged(list.size() + fresh.size());
    std::merge(list.begin(), list.end(), fresh.begin(), fresh.end(), merged.begin());
    list = std::move(merged);
  }

  // Progress counts space, not references (3-9 per triangle): the cells of a level
  // partition the root's volume. A flat scene has none and reports its end only.
  void credit(const Aabb& cell) const {
    if (root_volume_ > 0) interrupt_.done(cell.volume() / root_volume_);
  }

  std::span<const Triangle> tris_;
  std::span<const Aabb> boxes_;
  KdTreeSahConfig config_;
  const InterruptCheck interrupt_{config_.interrupt, "build()", "kdtree.sah", 1.0};
  double root_volume_ = 0;
  std::vector<std::uint8_t> side_;   // per triangle, valid within one partition
  std::vector<Aabb> box_;            // per straddling triangle, valid within one partition
  std::vector<std::uint32_t> straddlers_;
  std::size_t max_depth_ = kdtree_max_depth;
  KdTree tree_;
};

}  // namespace

KdTree build_kdtree_sah(std::span<const Triangle> tris, std::span<const Aabb> boxes,
                        const KdTreeSahConfig& config) {
  return Builder(tris, boxes, config).run();
}

}  // namespace hitscan
