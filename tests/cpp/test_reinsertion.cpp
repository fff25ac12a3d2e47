// Insertion-based optimisation (optimize/reinsertion.hpp): on median trees it lowers the SAH
// cost by a clear margin, on SAH trees it never raises it; the output is a well-formed
// depth-first Bvh2 (validate(), each subtree a contiguous range of prim_ids) with exactly the
// input's leaves; it is the same for any thread count, stays within the kernels' stack depth
// even when the SAH would want a deeper tree, keeps the duplicated references of a
// spatial-split tree, leaves trivial trees alone and honours max_iterations.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "builders/binned_sah.hpp"
#include "builders/median.hpp"
#include "builders/prim_ref.hpp"
#include "builders/spatial_split.hpp"
#include "geometry/triangle.hpp"
#include "layouts/bvh2.hpp"
#include "metrics/tree_quality.hpp"
#include "optimize/reinsertion.hpp"
#include "parallel/thread_pool.hpp"
#include "same_tree.hpp"
#include "scenes.hpp"
#include "hand_tree.hpp"

namespace hitscan::test {
namespace {

struct Input {
  std::vector<Aabb> boxes;
  Bvh2 bvh;
};

Input median_tree(const Mesh& mesh, std::uint32_t leaf = 4) {
  Input in{triangle_boxes(mesh), {}};
  std::vector<PrimRef> refs = make_prim_refs(in.boxes);
  in.bvh = build_median(refs, {leaf, 0}, ThreadPool::global());
  return in;
}

Input binned_tree(const Mesh& mesh) {
  Input in{triangle_boxes(mesh), {}};
  std::vector<PrimRef> refs = make_prim_refs(in.boxes);
  BinnedSahConfig config;
  config.bin_count = 16;
  config.max_leaf_size = 4;
  in.bvh = build_binned_sah(refs, config, ThreadPool::global());
  return in;
}

Bvh2 optimize(const Bvh2& bvh, ReinsertionConfig config = {},
              ReinsertionReport* report = nullptr) {
  return optimize_reinsertion(bvh, config, ThreadPool::global(), report);
}

// What validate() does not check (and what holds with duplicated references too): left
// child at i + 1, children's boxes inside the parent's, leaves met in depth-first order
// covering prim_ids from 0 to its end without gaps, depth within the kernels' stack.
std::string structure_error(const Bvh2& bvh) {
  if (bvh.nodes.empty()) return bvh.prim_ids.empty() ? "" : "prim ids without nodes";
  std::vector<std::uint32_t> stack{0};
  std::size_t offset = 0, visited = 0;
  while (!stack.empty()) {
    const std::uint32_t i = stack.back();
    stack.pop_back();
    if (i >= bvh.nodes.size() || ++visited > bvh.nodes.size()) return "bad node index";
    const Bvh2Node& n = bvh.nodes[i];
    if (n.is_leaf()) {
      if (n.index != offset) return "leaf " + std::to_string(i) + " out of depth-first order";
      offset += n.count;
      continue;
    }
    if (n.index <= i + 1 || n.index >= bvh.nodes.size()) return "bad right child";
    for (std::uint32_t c : {i + 1, n.index})
      if (!n.box.contains(bvh.nodes[c].box)) return "child box outside parent";
    stack.push_back(n.index);
    stack.push_back(i + 1);
  }
  if (visited != bvh.nodes.size()) return "unreachable nodes";
  if (offset != bvh.prim_ids.size()) return "prim_ids not covered by the leaves";
  if (bvh.depth() > bvh2_max_depth) return "deeper than the kernels' stack";
  return "";
}

// Each leaf's ids, sorted, and the list of them sorted: equal for trees with the same leaves.
std::vector<std::vector<std::uint32_t>> leaf_contents(const Bvh2& bvh) {
  std::vector<std::vector<std::uint32_t>> leaves;
  for (const Bvh2Node& n : bvh.nodes)
    if (n.is_leaf()) {
      leaves.emplace_back(bvh.prim_ids.begin() + n.index, bvh.prim_ids.begin() + n.index + n.count);
      std::sort(leaves.back().begin(), leaves.back().end());
    }
  std::sort(leaves.begin(), leaves.end());
  return leaves;
}


// One leaf per prim of `order`, each hanging off a spine: depth order.size().
Shape caterpillar(const std::vector<std::uint32_t>& order, std::size_t from = 0) {
  if (from + 1 == order.size()) return leaf({order[from]});
  return inner(leaf({order[from]}), caterpillar(order, from + 1));
}
// Halving `order` at every level: depth about log2(order.size()) + 1.
Shape balanced(const std::vector<std::uint32_t>& order, std::size_t lo, std::size_t hi) {
  if (hi - lo == 1) return leaf({order[lo]});
  const std::size_t mid = lo + (hi - lo) / 2;
  return inner(balanced(order, lo, mid), balanced(order, mid, hi));
}

Aabb cube(Vec3f lo, float size) {
  Aabb b;
  b.extend(lo);
  b.extend(lo + Vec3f{size, size, size});
  return b;
}

// Copies of `part` scaled and moved into `into`.
void add_scaled(Scene& into, const Scene& part, float scale, Vec3f offset) {
  for (std::size_t f = 0; f < part.face_count(); ++f)
    into.add_triangle(part.corner(f, 0) * scale + offset, part.corner(f, 1) * scale + offset,
                      part.corner(f, 2) * scale + offset);
}

// Random soups of random sizes and densities scattered in a large box. (A uniform soup is no
// test: its median tree is already close to the best over the same leaves.) Median splits
// cut through the gaps between clusters; reinsertion regroups them.
Scene clustered_soup(std::uint64_t seed, int clusters) {
  Rng rng(seed);
  Scene s;
  s.name = "clustered_soup";
  for (int c = 0; c < clusters; ++c) {
    const float radius = rng.uniform(1.0f, 16.0f);
    const Vec3f at = rng.in_box({0, 0, 0}, {100, 100, 100});
    add_scaled(s, random_soup(20 + rng.below(600), rng.next(), 0.1f), radius, at);
  }
  return s;
}

// Scene generators of different scales side by side.
Scene combined_scene() {
  Scene s;
  s.name = "combined";
  add_scaled(s, closed_sphere(12), 1, {0, 0, 0});
  add_scaled(s, closed_sphere(6), 4, {30, 0, 0});
  add_scaled(s, tiny_grid(40, 3), 10, {-20, 5, 0});
  add_scaled(s, slivers(500, 4), 3, {10, 20, 5});
  return s;
}

void expect_optimised(const Input& in, std::size_t prim_count, double min_gain,
                      const std::string& what) {
  SCOPED_TRACE(what);
  ReinsertionReport report;
  const Bvh2 out = optimize(in.bvh, {}, &report);
  ASSERT_EQ(out.validate(prim_count, in.boxes), "");
  ASSERT_EQ(structure_error(out), "");
  EXPECT_EQ(leaf_contents(out), leaf_contents(in.bvh));
  const SahCosts costs;
  const double before = sah_cost(in.bvh, costs), after = sah_cost(out, costs);
  EXPECT_LE(after, before * (1 - min_gain)) << "before " << before;
  EXPECT_NEAR(report.sah_before, before, 1e-9 * before);
  EXPECT_NEAR(report.sah_after, after, 1e-9 * after);
  EXPECT_GE(report.iterations, 1u);
  EXPECT_GE(report.seconds, 0.0);
}

TEST(Reinsertion, LowersSahOfMedianTreeOnRandomSoup) {
  for (const int clusters : {16, 40}) {
    const Mesh mesh = clustered_soup(21 + clusters, clusters).mesh();
    expect_optimised(median_tree(mesh), mesh.triangle_count(), 0.15, "clustered soup");
  }
}

TEST(Reinsertion, LowersSahOfMedianTreeOnSceneMesh) {
  const Mesh mesh = combined_scene().mesh();
  expect_optimised(median_tree(mesh), mesh.triangle_count(), 0.10, "combined");
  expect_optimised(median_tree(mesh, 1), mesh.triangle_count(), 0.25, "combined, leaves of 1");
}

TEST(Reinsertion, LowersSahOfMedianTreeOnSibenik) {
  const auto path = shared_scene_path("sibenik.ply");
  if (!path) GTEST_SKIP() << "shared scene sibenik.ply not found";
  const Mesh mesh = load_ply(*path).mesh();
  expect_optimised(median_tree(mesh), mesh.triangle_count(), 0.10, "sibenik");
}

TEST(Reinsertion, NeverRaisesSahOfBinnedSahTree) {
  for (const Scene& s : {random_soup(5000, 12, 0.05f), closed_sphere(20), coplanar(500, 5),
                         clustered_soup(31, 40), combined_scene()}) {
    SCOPED_TRACE(s.name);
    const Mesh mesh = s.mesh();
    const Input in = binned_tree(mesh);
    ReinsertionReport report;
    const Bvh2 out = optimize(in.bvh, {}, &report);
    ASSERT_EQ(out.validate(mesh.triangle_count(), in.boxes), "");
    ASSERT_EQ(structure_error(out), "");
    EXPECT_EQ(leaf_contents(out), leaf_contents(in.bvh));
    EXPECT_LE(sah_cost(out, {}), sah_cost(in.bvh, {}));
    EXPECT_LE(report.sah_after, report.sah_before);
    EXPECT_GE(report.iterations, 1u);
    // Binned SAH splits clusters too, if less than median splits do.
    if (s.name == "clustered_soup") {
      EXPECT_LT(sah_cost(out, {}), 0.95 * sah_cost(in.bvh, {}));
    }
  }
}

TEST(Reinsertion, KeepsLeavesAndTheirContents) {
  // Leaves of up to 7 prims (the median builder's leaves are not all alike).
  const Mesh mesh = clustered_soup(13, 16).mesh();
  const Input in = median_tree(mesh, 7);
  const Bvh2 out = optimize(in.bvh);
  ASSERT_FALSE(same_tree(out, in.bvh));  // something moved
  EXPECT_EQ(out.nodes.size(), in.bvh.nodes.size());
  EXPECT_EQ(out.prim_ids.size(), in.bvh.prim_ids.size());
  EXPECT_EQ(leaf_contents(out), leaf_contents(in.bvh));
  // Each output leaf keeps the box of the input leaf with the same contents.
  std::vector<std::pair<std::vector<std::uint32_t>, std::vector<float>>> a, b;
  for (const Bvh2* t : {&in.bvh, &out})
    for (const Bvh2Node& n : t->nodes)
      if (n.is_leaf()) {
        std::vector<std::uint32_t> ids(t->prim_ids.begin() + n.index,
                                       t->prim_ids.begin() + n.index + n.count);
        std::sort(ids.begin(), ids.end());
        (t == &out ? b : a)
            .push_back({ids, {n.box.lo.x, n.box.lo.y, n.box.lo.z, n.box.hi.x, n.box.hi.y, n.box.hi.z}});
      }
  std::sort(a.begin(), a.end());
  std::sort(b.begin(), b.end());
  EXPECT_EQ(a, b);
}

TEST(Reinsertion, TreatsLeavesAsOpaqueRangesWithDuplicatedIds) {
  // What a spatial-split builder makes: prim 0 (long) is referenced from two leaves, and
  // prim_ids holds more entries than there are prims. A caterpillar in a scrambled order
  // gives the optimiser something to do.
  std::vector<Aabb> boxes;
  Aabb longbox;
  longbox.extend(Vec3f{0, 0, 0});
  longbox.extend(Vec3f{40, 1, 1});
  boxes.push_back(longbox);
  for (int i = 1; i < 40; ++i) boxes.push_back(cube({float(i), 0, 0}, 0.5f));
  std::vector<std::uint32_t> order;
  for (std::uint32_t i = 1; i < 40; ++i) order.push_back((i * 17) % 39 + 1);
  Shape s = caterpillar(order);
  // Append prim 0 to two leaves: the first on the spine and one further down.
  s.kids[0].prims.push_back(0);
  s.kids[1].kids[1].kids[0].prims.push_back(0);
  const Bvh2 in = hand_tree(s, boxes);
  ASSERT_EQ(in.prim_ids.size(), 41u);
  ASSERT_EQ(in.validate(boxes.size(), boxes, References::duplicated), "");
  const Bvh2 out = optimize(in);
  ASSERT_FALSE(same_tree(out, in));
  ASSERT_EQ(out.validate(boxes.size(), boxes, References::duplicated), "");
  ASSERT_EQ(structure_error(out), "");
  EXPECT_EQ(out.prim_ids.size(), in.prim_ids.size());
  EXPECT_EQ(leaf_contents(out), leaf_contents(in));
  EXPECT_LT(sah_cost(out, {}), sah_cost(in, {}));
}

TEST(Reinsertion, KeepsTheReferencesOfASpatialSplitTree) {
  const Mesh mesh = combined_scene().mesh();
  const std::vector<Aabb> boxes = triangle_boxes(mesh);
  std::vector<PrimRef> refs = make_prim_refs(boxes);
  SpatialSplitConfig config;
  config.max_leaf_size = 4;
  const Bvh2 in = build_spatial_split(refs, make_triangles(mesh), config, ThreadPool::global());
  ASSERT_GT(in.prim_ids.size(), mesh.triangle_count());  // some triangles were split
  ReinsertionReport report;
  const Bvh2 out = optimize(in, {}, &report);
  ASSERT_EQ(out.validate(mesh.triangle_count(), boxes, References::duplicated), "");
  ASSERT_EQ(structure_error(out), "");
  EXPECT_EQ(leaf_contents(out), leaf_contents(in));
  EXPECT_LE(sah_cost(out, {}), sah_cost(in, {}));
  EXPECT_GE(report.iterations, 1u);
}

TEST(Reinsertion, SameTreeForAnyThreadCount) {
  // Leaves of one: enough nodes for the ranking to run in several chunks.
  const Mesh mesh = clustered_soup(14, 40).mesh();
  const Input in = median_tree(mesh, 1);
  ASSERT_GT(in.bvh.nodes.size(), 16000u);
  ReinsertionConfig one, all;
  one.threads = 1;
  all.threads = 0;
  const Bvh2 a = optimize(in.bvh, one), b = optimize(in.bvh, all), c = optimize(in.bvh, all);
  ASSERT_FALSE(same_tree(a, in.bvh));
  EXPECT_TRUE(same_tree(a, b));
  EXPECT_TRUE(same_tree(b, c));
}

TEST(Reinsertion, DeepCaterpillarStaysWithinStackDepth) {
  // Depth 60 over 60 random cubes: reinsertion may deepen parts of it on its way.
  Rng rng(15);
  std::vector<Aabb> boxes;
  std::vector<std::uint32_t> order;
  for (std::uint32_t i = 0; i < 60; ++i) {
    boxes.push_back(cube(rng.in_box({0, 0, 0}, {10, 10, 10}), rng.uniform(0.1f, 1.0f)));
    order.push_back(i);
  }
  const Bvh2 in = hand_tree(caterpillar(order), boxes);
  ASSERT_EQ(in.depth(), 60u);
  ReinsertionConfig config;
  config.batch_fraction = 0.2f;
  config.min_relative_gain = 0;
  const Bvh2 out = optimize(in, config);
  ASSERT_EQ(out.validate(boxes.size(), boxes), "");
  ASSERT_EQ(structure_error(out), "");
  EXPECT_LE(out.depth(), bvh2_max_depth);
  EXPECT_LT(sah_cost(out, {}), 0.8 * sah_cost(in, {}));
}

TEST(Reinsertion, DepthLimitHoldsWhereTheSahWantsADeeperTree) {
  // 120 nested cubes, each 1.1 times the size of the previous: a node's box is its largest
  // cube's, so the lowest-SAH tree is a caterpillar of depth 120, the smallest deepest (and
  // unconstrained reinsertion gets there). From a balanced tree the optimiser must stop at 64.
  std::vector<Aabb> boxes;
  std::vector<std::uint32_t> order;
  float size = 1;
  for (std::uint32_t i = 0; i < 120; ++i, size *= 1.1f) {
    boxes.push_back(cube({-size, -size, -size}, 2 * size));
    order.push_back(i);
  }
  const Bvh2 in = hand_tree(balanced(order, 0, order.size()), boxes);
  ASSERT_LE(in.depth(), 8u);
  ReinsertionConfig config;
  config.batch_fraction = 0.2f;
  config.min_relative_gain = 0;
  config.max_iterations = 500;
  const Bvh2 out = optimize(in, config);
  ASSERT_EQ(out.validate(boxes.size(), boxes), "");
  ASSERT_EQ(structure_error(out), "");
  EXPECT_LE(out.depth(), bvh2_max_depth);
  EXPECT_GE(out.depth(), 60u);  // the limit is what held it back
  EXPECT_LT(sah_cost(out, {}), 0.8 * sah_cost(in, {}));
}

TEST(Reinsertion, TrivialTreesUnchanged) {
  {
    ReinsertionReport report;
    const Bvh2 out = optimize(Bvh2{}, {}, &report);
    EXPECT_TRUE(out.nodes.empty());
    EXPECT_TRUE(out.prim_ids.empty());
    EXPECT_EQ(report.iterations, 0u);
  }
  const std::vector<Aabb> boxes{cube({0, 0, 0}, 1), cube({3, 0, 0}, 1), cube({0, 5, 0}, 2)};
  for (const Shape& s : {leaf({0}), leaf({2, 0, 1}), inner(leaf({1}), leaf({0, 2})),
                         inner(leaf({2}), leaf({1}))}) {
    const Bvh2 in = hand_tree(s, boxes);
    ReinsertionReport report;
    const Bvh2 out = optimize(in, {}, &report);
    EXPECT_TRUE(same_tree(out, in));
    EXPECT_EQ(report.iterations, 0u);
    EXPECT_EQ(report.sah_before, report.sah_after);
    EXPECT_NEAR(report.sah_before, sah_cost(in, {}), 1e-12);
  }
}

TEST(Reinsertion, SmallestMovableTree) {
  // ((b, c), a) with b and c far apart and a next to b: the only movable node is (b, c).
  const std::vector<Aabb> boxes{cube({0, 0, 0}, 1), cube({1.5f, 0, 0}, 1), cube({20, 0, 0}, 1)};
  const Bvh2 in = hand_tree(inner(inner(leaf({1}), leaf({2})), leaf({0})), boxes);
  const Bvh2 out = optimize(in);
  ASSERT_EQ(out.validate(3, boxes), "");
  ASSERT_EQ(structure_error(out), "");
  EXPECT_LT(sah_cost(out, {}), sah_cost(in, {}));
  // Now (a, b) are paired under the root.
  const Bvh2Node& pair = out.nodes[out.nodes[1].is_leaf() ? out.nodes[0].index : 1];
  ASSERT_FALSE(pair.is_leaf());
  EXPECT_EQ(pair.box.hi.x, 2.5f);
}

TEST(Reinsertion, MaxIterationsOneRunsOneBatch) {
  const Mesh mesh = clustered_soup(16, 16).mesh();
  const Input in = median_tree(mesh);
  ReinsertionReport full, one;
  optimize(in.bvh, {}, &full);
  EXPECT_GT(full.iterations, 1u);
  ReinsertionConfig config;
  config.max_iterations = 1;
  const Bvh2 out = optimize(in.bvh, config, &one);
  EXPECT_EQ(one.iterations, 1u);
  ASSERT_EQ(out.validate(mesh.triangle_count(), in.boxes), "");
  EXPECT_LT(sah_cost(out, {}), sah_cost(in.bvh, {}));
  EXPECT_GT(one.sah_after, full.sah_after);
}

TEST(Reinsertion, TimeBudgetStopsEarly) {
  const Mesh mesh = random_soup(20000, 17, 0.05f).mesh();
  const Input in = median_tree(mesh);
  ReinsertionConfig config;
  config.time_budget_seconds = 1e-9;
  ReinsertionReport report;
  const Bvh2 out = optimize(in.bvh, config, &report);
  EXPECT_EQ(report.iterations, 0u);
  EXPECT_TRUE(same_tree(out, in.bvh));
}

}  // namespace
}  // namespace hitscan::test
