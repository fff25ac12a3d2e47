// The SAH-optimal collapse of a binary BVH into a wide one: the wide tree it emits costs
// exactly the optimum found by brute force over every way to cut the binary tree into wide
// nodes (small trees), and it is a valid tree holding every triangle once.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "builders/collapse.hpp"
#include "builders/prim_ref.hpp"
#include "builders/sweep_sah.hpp"
#include "layouts/bvh2.hpp"
#include "layouts/bvhn.hpp"
#include "parallel/thread_pool.hpp"
#include "scenes.hpp"

namespace hitscan::test {
namespace {

double area(const Aabb& b) { return double(b.half_area()); }
double blocks(std::uint32_t n) { return double((n + 3) / 4); }

// The wide SAH cost (times the root's area) of an emitted wide tree.
template <int N>
double wide_cost(const BvhN<N>& w, std::uint32_t node = 0) {
  double c = node == 0 ? area(w.root_box) * wide_node_cost : 0.0;
  for (int k = 0; k < N; ++k) {
    if (!w.nodes[node].used(k)) continue;
    const double a = area(w.nodes[node].box(k));
    if (w.nodes[node].blocks[k] == 0)
      c += a * wide_node_cost + wide_cost(w, w.nodes[node].child[k]);
    else
      c += a * wide_block_cost * w.nodes[node].blocks[k];
  }
  return c;
}

// Brute force: every cut of a binary subtree (a set of its nodes covering each leaf once)
// with at most `limit` members, each wide node's slots being one such cut.
template <int N>
struct BruteForce {
  const Bvh2& bvh;
  std::vector<std::uint32_t> count;  // references below each node

  explicit BruteForce(const Bvh2& b) : bvh(b), count(b.nodes.size()) {
    for (std::size_t i = b.nodes.size(); i-- > 0;)
      count[i] = b.nodes[i].is_leaf() ? b.nodes[i].count
                                      : count[i + 1] + count[b.nodes[i].index];
  }
  std::vector<std::vector<std::uint32_t>> cuts(std::uint32_t b, std::size_t limit) const {
    std::vector<std::vector<std::uint32_t>> out{{b}};
    if (bvh.nodes[b].is_leaf() || limit < 2) return out;
    for (const auto& l : cuts(b + 1, limit - 1))
      for (const auto& r : cuts(bvh.nodes[b].index, limit - l.size())) {
        std::vector<std::uint32_t> both = l;
        both.insert(both.end(), r.begin(), r.end());
        out.push_back(both);
      }
    return out;
  }
  // The cheapest wide node whose slots hold the cuts of b's two children.
  double node(std::uint32_t b) const {
    double best = std::numeric_limits<double>::infinity();
    for (const auto& l : cuts(b + 1, N - 1))
      for (const auto& r : cuts(bvh.nodes[b].index, N - l.size())) {
        double c = 0;
        for (std::uint32_t s : l) c += slot(s);
        for (std::uint32_t s : r) c += slot(s);
        best = std::min(best, c);
      }
    return best;
  }
  // Subtree b in one slot: a leaf (binary leaves, and subtrees of up to 4 triangles) or a node.
  double slot(std::uint32_t b) const {
    const double a = area(bvh.nodes[b].box);
    const double leaf = a * wide_block_cost * blocks(count[b]);
    if (bvh.nodes[b].is_leaf()) return leaf;
    const double inner = a * wide_node_cost + node(b);
    return count[b] <= 4 ? std::min(leaf, inner) : inner;
  }
  double optimum() const { return area(bvh.nodes[0].box) * wide_node_cost + node(0); }
};

template <int N>
void expect_optimal(std::size_t triangles, std::uint64_t seed, std::uint32_t leaf_size) {
  SCOPED_TRACE("N " + std::to_string(N) + ", " + std::to_string(triangles) + " triangles, seed " +
               std::to_string(seed) + ", binary leaves up to " + std::to_string(leaf_size));
  const Mesh mesh = random_soup(triangles, seed, 0.3f).mesh();
  const std::vector<Aabb> boxes = triangle_boxes(mesh);
  std::vector<PrimRef> refs = make_prim_refs(boxes);
  // Leaf cost well above the node cost: the binary tree goes down to small leaves.
  const Bvh2 bvh = build_sweep_sah(refs, {1, leaf_size, {0.2f, 1.0f}, 1}, ThreadPool::global());
  ASSERT_FALSE(bvh.nodes[0].is_leaf());
  const BvhN<N> wide = collapse_to_wide<N>(bvh, make_triangles(mesh), 4);
  EXPECT_EQ(wide.validate(triangles, boxes), "");
  const double got = wide_cost(wide), want = BruteForce<N>(bvh).optimum();
  EXPECT_NEAR(got, want, 1e-5 * want);
}

TEST(SahOptimalCollapse, MatchesBruteForceOnSmallTrees) {
  for (std::uint64_t seed = 1; seed <= 6; ++seed) {
    for (std::uint32_t leaf : {1u, 2u, 4u}) {
      expect_optimal<4>(24, seed, leaf);
      expect_optimal<8>(16, seed, leaf);
    }
  }
}

}  // namespace
}  // namespace hitscan::test
