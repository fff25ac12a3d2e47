#include "optimize/reinsertion.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <utility>
#include <vector>

#include "parallel/interrupt.hpp"

namespace hitscan {

namespace {

constexpr std::uint32_t none = ~0u;
constexpr double infinity = std::numeric_limits<double>::infinity();

HITSCAN_INLINE Aabb merge(const Aabb& a, const Aabb& b) {
  Aabb r = a;
  r.extend(b);
  return r;
}

HITSCAN_INLINE bool same_box(const Aabb& a, const Aabb& b) {
  return a.lo.x == b.lo.x && a.lo.y == b.lo.y && a.lo.z == b.lo.z && a.hi.x == b.hi.x &&
         a.hi.y == b.hi.y && a.hi.z == b.hi.z;
}

// merge(a, b).precise_half_area() for boxes that hold something (every node's does): the
// emptiness test skipped, the search's innermost arithmetic.
HITSCAN_INLINE double merged_half_area(const Aabb& a, const Aabb& b) {
  const double x = double(std::max(a.hi.x, b.hi.x)) - std::min(a.lo.x, b.lo.x);
  const double y = double(std::max(a.hi.y, b.hi.y)) - std::min(a.lo.y, b.lo.y);
  const double z = double(std::max(a.hi.z, b.hi.z)) - std::min(a.lo.z, b.lo.z);
  return x * y + y * z + z * x;
}

// The working form: explicit children and parent links, so that subtrees can be cut and
// grafted in O(depth). Node indices are those of the input; inner nodes are only ever reused
// as inner nodes, so every index stays in the tree after each complete move.
struct Node {
  Aabb box;
  double area = 0;
  std::uint32_t parent = none;
  std::uint32_t child[2] = {none, none};
  std::uint32_t first = 0;   // leaf: start of its range in the input's prim_ids
  std::uint32_t height = 1;  // leaves 1; kept exact so the depth limit can be enforced
  std::uint16_t count = 0;   // > 0 for a leaf
  std::uint8_t axis = 0;

  bool leaf() const { return count != 0; }
};

struct Tree {
  std::vector<Node> nodes;
  std::uint32_t root = 0;
};

Tree from_bvh2(const Bvh2& bvh) {
  Tree t;
  t.nodes.resize(bvh.nodes.size());
  for (std::size_t i = 0; i < bvh.nodes.size(); ++i) {
    const Bvh2Node& in = bvh.nodes[i];
    Node& n = t.nodes[i];
    n.box = in.box;
    n.area = in.box.precise_half_area();
    n.axis = in.axis;
    if (in.is_leaf()) {
      n.first = in.index;
      n.count = in.count;
    } else {
      const auto self = static_cast<std::uint32_t>(i);
      n.child[0] = self + 1;
      n.child[1] = in.index;
      t.nodes[self + 1].parent = self;
      t.nodes[in.index].parent = self;
    }
  }
  // Depth-first order puts children after their parent: one backward pass gives heights.
  for (std::size_t i = t.nodes.size(); i-- > 0;) {
    Node& n = t.nodes[i];
    if (!n.leaf())
      n.height = 1 + std::max(t.nodes[n.child[0]].height, t.nodes[n.child[1]].height);
  }
  return t;
}

Bvh2 to_bvh2(const Tree& t, const Bvh2& input) {
  Bvh2 out;
  out.nodes.reserve(t.nodes.size());
  out.prim_ids.reserve(input.prim_ids.size());
  // (working node, output index of the parent whose right child it is, or none)
  std::vector<std::pair<std::uint32_t, std::uint32_t>> stack{{t.root, none}};
  while (!stack.empty()) {
    const auto [from, patch] = stack.back();
    stack.pop_back();
    const auto at = static_cast<std::uint32_t>(out.nodes.size());
    if (patch != none) out.nodes[patch].index = at;
    const Node& n = t.nodes[from];
    Bvh2Node o;
    o.box = n.box;
    o.axis = n.axis;
    if (n.leaf()) {
      // Leaves are emitted in depth-first order, so every subtree owns a contiguous range.
      o.index = static_cast<std::uint32_t>(out.prim_ids.size());
      o.count = n.count;
      out.prim_ids.insert(out.prim_ids.end(), input.prim_ids.begin() + n.first,
                          input.prim_ids.begin() + n.first + n.count);
    } else {
      stack.push_back({n.child[1], at});
      stack.push_back({n.child[0], none});
    }
    out.nodes.push_back(o);
  }
  return out;
}

// Every inner node's box, area and height are exactly those of its children: what the
// early stops of Optimizer::refit rely on, checked in debug builds.
[[maybe_unused]] bool boxes_fit(const Tree& t) {
  for (const Node& n : t.nodes) {
    if (n.leaf() || (n.parent == none && &n != &t.nodes[t.root])) continue;
    const Node &a = t.nodes[n.child[0]], &b = t.nodes[n.child[1]];
    const Aabb box = merge(a.box, b.box);
    const double area = box.precise_half_area();
    // Bitwise, so that boxes of NaN coordinates compare too.
    if (std::memcmp(&box, &n.box, sizeof box) != 0 || std::memcmp(&area, &n.area, sizeof area) != 0 ||
        n.height != 1 + std::max(a.height, b.height))
      return false;
  }
  return true;
}

class Optimizer {
 public:
  Optimizer(Tree tree, const SahCosts& costs, std::size_t depth_limit)
      : tree_(std::move(tree)), costs_(costs), depth_limit_(depth_limit) {}

  Tree& tree() { return tree_; }
  std::size_t depth() const { return tree_.nodes[tree_.root].height; }

  // Same formula as metrics' sah_cost, on the working form.
  double sah() const {
    double inner = 0, leaves = 0;
    for (const Node& n : tree_.nodes) {
      if (n.leaf()) leaves += n.area * n.count;
      else inner += n.area;
    }
    return (costs_.node * inner + costs_.triangle * leaves) / tree_.nodes[tree_.root].area;
  }

  // One batch: the most inefficient inner nodes not yet taken in this round, each removed
  // with its parent and its two children reinserted. Without rounds the same locally optimal
  // nodes would top the ranking batch after batch; a round ends when too few are left.
  // Returns the change of the inner nodes' area sum (<= 0: every kept move lowers it).
  template <typename OutOfTime>
  double batch(float fraction, ThreadPool& pool, unsigned threads, OutOfTime&& out_of_time) {
    std::vector<Node>& nodes = tree_.nodes;
    if (inner_.empty()) {
      // Moves keep inner nodes inner: the list of them, made once, is all a batch ranks.
      place_.assign(nodes.size(), none);
      for (std::size_t i = 0; i < nodes.size(); ++i)
        if (!nodes[i].leaf()) {
          place_[i] = static_cast<std::uint32_t>(inner_.size());
          inner_.push_back(static_cast<std::uint32_t>(i));
        }
      measure_.resize(inner_.size());
      touched_flag_.assign(nodes.size(), 0);
      pool.parallel_for(inner_.size(), 4096, threads, [&](std::size_t begin, std::size_t end) {
        for (std::size_t j = begin; j < end; ++j) measure_[j] = measure(inner_[j]);
      });
    } else {
      // Only the nodes the last batch's moves touched can have another measure.
      for (const std::uint32_t i : touched_)
        if (place_[i] != none) measure_[place_[i]] = measure(i);
    }
    for (const std::uint32_t i : touched_) touched_flag_[i] = 0;
    touched_.clear();
    HITSCAN_ASSERT(measures_current());
    // Inner nodes but the root are the candidates; callers ensure there are some.
    const std::size_t movable = (nodes.size() - 1) / 2 - 1;
    const double wanted = std::isfinite(fraction) ? double(fraction) * double(movable + 1) : 0.0;
    // At least a few dozen nodes per batch: on a small tree 1% is one or two nodes, whose
    // batch would often find nothing and stop the optimisation at once.
    constexpr std::size_t min_batch = 32;
    std::size_t k = std::min(movable, min_batch);
    if (wanted >= double(movable)) k = movable;
    else if (wanted > double(k)) k = static_cast<std::size_t>(wanted);
    taken_.resize(nodes.size(), 0);
    // The k worst need not be selected from all the nodes: measures change little from one
    // batch to the next, so the ones at least half the last batch's k-th measure nearly
    // always include k, and then they include the k worst (anything above the k-th is
    // above the floor). Otherwise all are taken. The selection is the same either way.
    const auto collect = [&](double floor) {
      candidates_.clear();
      for (std::size_t j = 0; j < inner_.size(); ++j)
        if (measure_[j] >= floor && taken_[inner_[j]] != round_)
          candidates_.push_back({measure_[j], inner_[j]});
    };
    for (int attempt = 0; attempt < 2; ++attempt) {
      collect(floor_);
      if (candidates_.size() < k && floor_ > 0) collect(0.0);
      if (candidates_.size() >= k) break;
      ++round_;
    }
    k = std::min(k, candidates_.size());  // fewer only with NaN boxes
    if (k == 0) return 0.0;
    // A strict total order (measure, then index), so the selection is the same on every run.
    // The measure travels with the index: the selection compares without a lookup.
    const auto worse_first = [](const Candidate& a, const Candidate& b) {
      return a.measure != b.measure ? a.measure > b.measure : a.node < b.node;
    };
    std::nth_element(candidates_.begin(), candidates_.begin() + std::ptrdiff_t(k - 1),
                     candidates_.end(), worse_first);
    std::sort(candidates_.begin(), candidates_.begin() + std::ptrdiff_t(k), worse_first);
    floor_ = 0.5 * candidates_[k - 1].measure;
    double delta = 0;
    for (std::size_t j = 0; j < k; ++j) {
      if ((j & 63) == 63 && out_of_time()) break;
      const std::uint32_t n = candidates_[j].node;
      taken_[n] = round_;
      // Earlier moves of this batch may have made it the root; any other inner node still
      // has a parent and can move.
      if (nodes[n].parent != none) delta += reinsert_children(n);
    }
    return delta;
  }

 private:
  struct Entry {
    double induced;       // growth of the ancestors that node's children inherit
    std::uint32_t node;   // an inner node whose children are to be evaluated
    std::uint32_t depth;  // of those children
  };
  // A(N) * M_sum * M_min = A(N)^3 / (0.5 (A(L) + A(R)) * min(A(L), A(R))) of inner node i;
  // -1 for the root, which cannot move.
  double measure(std::uint32_t i) const {
    const Node& n = tree_.nodes[i];
    if (n.parent == none) return -1;
    const double al = tree_.nodes[n.child[0]].area, ar = tree_.nodes[n.child[1]].area;
    const double denom = 0.5 * (al + ar) * std::min(al, ar);
    return n.area <= 0 ? 0.0 : denom > 0 ? n.area * n.area * n.area / denom : infinity;
  }
  [[maybe_unused]] bool measures_current() const {
    for (std::size_t j = 0; j < inner_.size(); ++j) {
      const double m = measure(inner_[j]);
      if (std::memcmp(&m, &measure_[j], sizeof m) != 0) return false;
    }
    return true;
  }
  // Records that node i's measure may have changed: its area, its children or whether it is
  // the root. A node whose area changes touches its parent too (the walks of refit do).
  void touch(std::uint32_t i) {
    if (touched_flag_[i]) return;
    touched_flag_[i] = 1;
    touched_.push_back(i);
  }

  void set_axis(std::uint32_t i) {
    Node& n = tree_.nodes[i];
    const Vec3f a = tree_.nodes[n.child[0]].box.centroid(), b = tree_.nodes[n.child[1]].box.centroid();
    const Vec3f d = a - b;
    n.axis = static_cast<std::uint8_t>(
        largest_axis({std::fabs(d.x), std::fabs(d.y), std::fabs(d.z)}));
  }

  // Box, area and height of inner node i from its children.
  void fit(std::uint32_t i) {
    touch(i);
    Node& n = tree_.nodes[i];
    const Node &a = tree_.nodes[n.child[0]], &b = tree_.nodes[n.child[1]];
    n.box = merge(a.box, b.box);
    n.area = n.box.precise_half_area();
    n.height = 1 + std::max(a.height, b.height);
  }

  // Boxes, areas and heights from i up to the root, for an i whose children changed below
  // a tree that agrees with i's stored box and height; returns the change of the areas'
  // sum. Where a node's box and height come out as stored, its ancestors see no change: the
  // walk stops there (most moves change only a few levels).
  double refit(std::uint32_t i) {
    std::vector<Node>& nodes = tree_.nodes;
    double delta = 0;
    while (i != none) {
      Node& n = nodes[i];
      const Node &a = nodes[n.child[0]], &b = nodes[n.child[1]];
      const Aabb box = merge(a.box, b.box);
      const std::uint32_t height = 1 + std::max(a.height, b.height);
      touch(i);  // its children changed, or a child's area did
      if (height == n.height && same_box(box, n.box)) break;
      n.box = box;
      const double area = n.box.precise_half_area();
      delta += area - n.area;
      n.area = area;
      n.height = height;
      i = n.parent;
    }
    return delta;
  }

  void set_root(std::uint32_t root, std::uint32_t old_root) {
    touch(root), touch(old_root);
    tree_.root = root;
  }

  void replace_child(std::uint32_t parent, std::uint32_t old_child, std::uint32_t new_child) {
    touch(parent);
    Node& p = tree_.nodes[parent];
    p.child[p.child[0] == old_child ? 0 : 1] = new_child;
    tree_.nodes[new_child].parent = parent;
  }

  // Branch and bound over the tree for the sibling Y of x that adds the least inner-node
  // area: A(Y u x) for the new node plus the growth of Y's ancestors. The growth only adds
  // up going down, so a node whose inherited growth plus A(x) already reaches the best cost
  // cannot lead anywhere better. Positions that would pass the depth limit are skipped.
  // The stack holds inner nodes whose two children are still to be evaluated (the children
  // inherit the same growth).
  std::uint32_t find_sibling(std::uint32_t x) {
    const std::uint32_t y = search<true>(x);
    // Nothing within the depth limit (the move is then undone): the best place at all.
    return y != none ? y : search<false>(x);
  }

  template <bool WithinDepthLimit>
  std::uint32_t search(std::uint32_t x) {
    const std::vector<Node>& nodes = tree_.nodes;
    const Aabb box = nodes[x].box;
    const double area = nodes[x].area;
    const std::uint32_t height = nodes[x].height;
    double best = infinity;
    std::uint32_t best_node = none;
    // Evaluates y, at `depth`, as x's sibling; returns the growth y's children inherit.
    const auto visit = [&](std::uint32_t y, double induced, std::uint32_t depth) {
      const Node& n = nodes[y];
      const double total = induced + merged_half_area(n.box, box);
      if (total < best &&
          (!WithinDepthLimit || depth + std::max(height, n.height) <= depth_limit_)) {
        best = total;
        best_node = y;
      }
      return total - n.area;
    };
    // Depth first, the child of least growth first: its greedy descent finds a good bound
    // at once, which prunes most of the rest. The bound test is repeated at pop time, as
    // the bound may have dropped since the push.
    stack_.clear();
    const double root_induced = visit(tree_.root, 0.0, 1);
    if (!nodes[tree_.root].leaf() && root_induced + area < best)
      stack_.push_back({root_induced, tree_.root, 2});
    while (!stack_.empty()) {
      const Entry e = stack_.back();
      stack_.pop_back();
      if (e.induced + area >= best) continue;
      const std::uint32_t c0 = nodes[e.node].child[0], c1 = nodes[e.node].child[1];
      const double i0 = visit(c0, e.induced, e.depth), i1 = visit(c1, e.induced, e.depth);
      const Entry near = {i0, c0, e.depth + 1}, far = {i1, c1, e.depth + 1};
      const bool swap = i1 < i0;
      const Entry& first = swap ? far : near;
      const Entry& second = swap ? near : far;
      if (!nodes[second.node].leaf() && second.induced + area < best) stack_.push_back(second);
      if (!nodes[first.node].leaf() && first.induced + area < best) stack_.push_back(first);
    }
    return best_node;
  }

  // Makes the detached subtree x the sibling of its best position, with `spare` (a detached
  // inner node) as their new parent. Returns the change of the inner nodes' area sum.
  double insert(std::uint32_t x, std::uint32_t spare) {
    const std::uint32_t y = find_sibling(x);
    std::vector<Node>& nodes = tree_.nodes;
    const std::uint32_t q = nodes[y].parent;
    Node& f = nodes[spare];
    f.child[0] = y;
    f.child[1] = x;
    f.count = 0;
    f.parent = q;
    nodes[y].parent = spare;
    nodes[x].parent = spare;
    touch(spare);
    if (q == none) set_root(spare, y);
    else replace_child(q, y, spare);
    set_axis(spare);
    f.box = merge(nodes[y].box, nodes[x].box);
    f.area = f.box.precise_half_area();
    f.height = 1 + std::max(nodes[y].height, nodes[x].height);
    double delta = f.area;
    if (q != none) {
      set_axis(q);
      delta += refit(q);
    }
    return delta;
  }

  // Takes x and its parent out (x's sibling takes the parent's place); returns the parent.
  std::uint32_t cut(std::uint32_t x, double& delta) {
    std::vector<Node>& nodes = tree_.nodes;
    const std::uint32_t f = nodes[x].parent;
    const Node& fn = nodes[f];
    const std::uint32_t sibling = fn.child[0] == x ? fn.child[1] : fn.child[0];
    const std::uint32_t g = fn.parent;
    delta -= fn.area;
    if (g == none) {
      nodes[sibling].parent = none;
      set_root(sibling, f);
    } else {
      replace_child(g, f, sibling);
      set_axis(g);
      delta += refit(g);
    }
    nodes[x].parent = none;
    return f;
  }

  // Removes n and its parent, reinserts n's children (the larger first, as it constrains the
  // smaller one's position more than the reverse) with n and the parent as the new inner
  // nodes. Undone unless the area sum drops, so the cost never rises; also undone past the
  // depth limit (possible only when no position within it was found). Returns the change of
  // the inner nodes' area sum (0 when undone).
  double reinsert_children(std::uint32_t n) {
    std::vector<Node>& nodes = tree_.nodes;
    const Node saved_n = nodes[n];
    const std::uint32_t p = nodes[n].parent;
    const Node saved_p = nodes[p];
    const std::uint32_t sibling = saved_p.child[0] == n ? saved_p.child[1] : saved_p.child[0];
    // Gains below this are rounding: taking them would let equivalent trees trade places.
    const double noise = 1e-9 * (saved_n.area + saved_p.area);
    double delta = 0;
    cut(n, delta);
    std::uint32_t a = saved_n.child[0], b = saved_n.child[1];
    delta -= nodes[n].area;
    nodes[a].parent = nodes[b].parent = none;
    if (nodes[b].area > nodes[a].area) std::swap(a, b);
    delta += insert(a, n);
    delta += insert(b, p);
    if (delta < -noise && depth() <= depth_limit_) return delta;
    // Back to where it was: the cuts in reverse order restore the tree without n and p.
    double ignored = 0;
    cut(b, ignored);
    cut(a, ignored);
    const std::uint32_t g = nodes[sibling].parent;
    nodes[n].child[0] = saved_n.child[0];
    nodes[n].child[1] = saved_n.child[1];
    nodes[n].parent = p;
    nodes[n].axis = saved_n.axis;
    nodes[a].parent = nodes[b].parent = n;
    nodes[p].child[0] = saved_p.child[0];
    nodes[p].child[1] = saved_p.child[1];
    nodes[p].parent = g;
    nodes[p].axis = saved_p.axis;
    nodes[sibling].parent = p;
    if (g == none) set_root(p, sibling);
    else replace_child(g, sibling, p);
    // n and p hold the boxes of their trial places, which the tree above them never saw:
    // both are recomputed outright, the walk's early stop applies from g up.
    fit(n), fit(p);
    if (g != none) refit(g);
    return 0.0;
  }

  Tree tree_;
  SahCosts costs_;
  std::size_t depth_limit_;
  std::vector<Entry> stack_;
  std::vector<std::uint32_t> inner_;  // the inner nodes, in index order
  std::vector<double> measure_;       // of inner_[j], this batch; -1: not a candidate
  double floor_ = 0;                  // half the last batch's k-th measure (see batch)
  std::vector<std::uint32_t> place_;  // j with inner_[j] == i, none for leaves
  std::vector<std::uint32_t> touched_;        // nodes whose measure may have changed
  std::vector<std::uint8_t> touched_flag_;  // whether a node is in touched_
  struct Candidate {
    double measure;
    std::uint32_t node;
  };
  std::vector<Candidate> candidates_;
  std::vector<std::uint32_t> taken_;  // round in which each node was last taken
  std::uint32_t round_ = 1;
};

}  // namespace

Bvh2 optimize_reinsertion(const Bvh2& bvh, const ReinsertionConfig& config, ThreadPool& pool,
                          ReinsertionReport* report) {
  using Clock = std::chrono::steady_clock;
  const Clock::time_point start = Clock::now();
  const auto elapsed = [&] { return std::chrono::duration<double>(Clock::now() - start).count(); };
  const auto finish = [&](std::uint32_t iterations, double before, double after) {
    if (report) *report = {iterations, before, after, elapsed()};
  };

  // Root and two leaves at most, or a flat scene: nothing can move.
  if (bvh.nodes.size() < 5 || !(bvh.nodes[0].box.precise_half_area() > 0)) {
    const double s = sah_cost(bvh, config.costs);
    finish(0, s, s);
    return bvh;
  }

  // An input already past the limit (no builder here makes one) must not get deeper still.
  // (The working form's root height is the input's depth.)
  Tree tree = from_bvh2(bvh);
  const std::size_t limit = std::max<std::size_t>(bvh2_max_depth, tree.nodes[tree.root].height);
  Optimizer opt(std::move(tree), config.costs, limit);
  const double before = opt.sah();
  // Asked between batches and every 64 moves: also where an interrupt stops the work.
  // Progress is a share of the iteration limit; without one the end is not known in advance.
  const InterruptCheck interrupt(config.interrupt, "build()", "bvh2.optimized",
                                 double(config.max_iterations));
  const auto out_of_time = [&] {
    interrupt.check();
    return config.time_budget_seconds > 0 && elapsed() >= config.time_budget_seconds;
  };

  // A batch takes other nodes than the last one did, so one poor batch does not mean the
  // tree has converged: stop after `patience` batches in a row below the gain threshold.
  // Every kept move lowers the area sum, so the tree only gets better: its cost is followed
  // through the moves' area changes (the root's box never changes) instead of a pass over
  // the tree per batch, and the exact cost is taken once at the end.
  constexpr int patience = 3;
  int poor_batches = 0;
  std::uint32_t iterations = 0;
  const double cost_per_area = double(config.costs.node) / opt.tree().nodes[opt.tree().root].area;
  double sah = before;
  while (!(config.max_iterations && iterations >= config.max_iterations) && !out_of_time()) {
    const double gain = -opt.batch(config.batch_fraction, pool, config.threads, out_of_time) *
                        cost_per_area / sah;
    sah *= 1 - gain;
    ++iterations;
    interrupt.done(1);
    // Gains below 1e-9 are rounding, not progress (with min_relative_gain = 0 too).
    const bool better = gain > 1e-9;
    poor_batches = better && gain >= config.min_relative_gain ? 0 : poor_batches + 1;
    if (poor_batches == patience) break;
  }
  HITSCAN_ASSERT(opt.depth() <= limit);
  HITSCAN_ASSERT(boxes_fit(opt.tree()));
  interrupt.finish();
  // The margin keeps a gain lost in summation order (the metric sums in another order) from
  // ever reporting a worse tree as better.
  const double after = opt.sah();
  const bool improved = after < before * (1 - 1e-9);
  finish(iterations, before, improved ? after : before);
  return improved ? to_bvh2(opt.tree(), bvh) : bvh;
}

}  // namespace hitscan
