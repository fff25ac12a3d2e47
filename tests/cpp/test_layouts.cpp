// Layout invariants after every builder: Bvh2::validate() (each triangle referenced exactly
// once, child boxes inside the parent's, leaf boxes around their triangles) on every generator,
// for several leaf sizes and thread counts; and validate() itself can fail.
#include <gtest/gtest.h>

#include <cstring>
#include <string>
#include <vector>

#include "builders/median.hpp"
#include "builders/prim_ref.hpp"
#include "hitscan/accel.hpp"
#include "layouts/bvh2.hpp"
#include "parallel/thread_pool.hpp"
#include "scenes.hpp"
#include "traversal/bvh2.hpp"

namespace hitscan::test {
namespace {

Bvh2 build_median_tree(const Mesh& mesh, std::uint32_t leaf, unsigned threads) {
  std::vector<PrimRef> refs = make_prim_refs(triangle_boxes(mesh));
  return build_median(refs, {leaf, threads}, ThreadPool::global());
}

bool same_tree(const Bvh2& a, const Bvh2& b) {
  if (a.nodes.size() != b.nodes.size() || a.prim_ids != b.prim_ids) return false;
  for (std::size_t i = 0; i < a.nodes.size(); ++i) {
    const Bvh2Node &x = a.nodes[i], &y = b.nodes[i];
    if (x.index != y.index || x.count != y.count || x.axis != y.axis ||
        std::memcmp(&x.box, &y.box, sizeof x.box) != 0)
      return false;
  }
  return true;
}

// Checks what validate() does not: leaf sizes within the limit, depth within the kernels' stack.
void expect_well_formed(const Bvh2& bvh, std::uint32_t leaf, std::size_t prims) {
  for (const Bvh2Node& n : bvh.nodes)
    if (n.is_leaf()) {
      ASSERT_LE(n.count, leaf);
    }
  EXPECT_LE(bvh.depth(), bvh2_max_depth);
  EXPECT_EQ(bvh.prim_ids.size(), prims);
  EXPECT_EQ(bvh.leaf_count(), (bvh.nodes.size() + 1) / 2);  // a full binary tree
}

TEST(PrimRefs, BoxesAndCentroids) {
  const Scene s = random_soup(50, 1);
  const Mesh mesh = s.mesh();
  const auto boxes = triangle_boxes(mesh);
  const auto refs = make_prim_refs(boxes);
  ASSERT_EQ(refs.size(), 50u);
  for (std::size_t i = 0; i < refs.size(); ++i) {
    EXPECT_EQ(refs[i].id, i);
    for (int k = 0; k < 3; ++k) {
      const Vec3f p = s.corner(i, k);
      for (int a = 0; a < 3; ++a) {
        EXPECT_LE(boxes[i].lo[a], p[a]);
        EXPECT_GE(boxes[i].hi[a], p[a]);
        EXPECT_EQ(refs[i].centroid[a], (boxes[i].lo[a] + boxes[i].hi[a]) * 0.5f);
      }
    }
  }
}

TEST(MedianBuilder, ValidOnEveryGenerator) {
  for (const Case& c : generator_cases()) {
    const Mesh mesh = c.scene.mesh();
    const auto boxes = triangle_boxes(mesh);
    for (std::uint32_t leaf : {1u, 2u, 3u, 4u, 8u, 16u, 1000u}) {
      for (unsigned threads : {1u, 2u}) {
        SCOPED_TRACE(c.scene.name + " leaf " + std::to_string(leaf) + " threads " +
                     std::to_string(threads));
        const Bvh2 bvh = build_median_tree(mesh, leaf, threads);
        EXPECT_EQ(bvh.validate(mesh.triangle_count(), boxes), "");
        expect_well_formed(bvh, leaf, mesh.triangle_count());
      }
    }
  }
}

// Above the builder's parallel threshold, so that threads = 2 really builds subtrees in
// parallel; the tree must not depend on the thread count.
TEST(MedianBuilder, ParallelBuildIsValidAndIdentical) {
  const Mesh mesh = random_soup(20000, 5, 0.05f).mesh();
  const auto boxes = triangle_boxes(mesh);
  for (std::uint32_t leaf : {1u, 4u}) {
    SCOPED_TRACE("leaf " + std::to_string(leaf));
    const Bvh2 one = build_median_tree(mesh, leaf, 1);
    const Bvh2 two = build_median_tree(mesh, leaf, 2);
    const Bvh2 all = build_median_tree(mesh, leaf, 0);
    EXPECT_EQ(one.validate(mesh.triangle_count(), boxes), "");
    EXPECT_EQ(two.validate(mesh.triangle_count(), boxes), "");
    expect_well_formed(two, leaf, mesh.triangle_count());
    EXPECT_TRUE(same_tree(one, two));
    EXPECT_TRUE(same_tree(one, all));
  }
}

TEST(MedianBuilder, ValidOnSharedScenes) {
  const auto path = shared_scene_path("sibenik.ply");  // has zero-area triangles
  if (!path) GTEST_SKIP() << "shared scenes not present at " << HITSCAN_SHARED_SCENES_DIR;
  const Mesh mesh = load_ply(*path).mesh();
  EXPECT_GT(mesh.degenerate_count(), 0u);
  const auto boxes = triangle_boxes(mesh);
  for (unsigned threads : {1u, 2u}) {
    const Bvh2 bvh = build_median_tree(mesh, 4, threads);
    EXPECT_EQ(bvh.validate(mesh.triangle_count(), boxes), "");
    expect_well_formed(bvh, 4, mesh.triangle_count());
  }
}

TEST(MedianBuilder, StatsOfTheRegisteredStructure) {
  const Mesh mesh = random_soup(1000, 8).mesh();
  const Bvh2 bvh = build_median_tree(mesh, 4, 1);
  const Accel accel = Accel::build(mesh, {"bvh2.median", 1, 4});
  const AccelStats s = accel.stats();
  EXPECT_EQ(s.structure, "bvh2.median");
  EXPECT_EQ(s.triangles, 1000u);
  EXPECT_EQ(s.nodes, bvh.nodes.size());
  EXPECT_EQ(s.leaves, bvh.leaf_count());
  EXPECT_EQ(s.depth, bvh.depth());
  EXPECT_GT(s.memory_bytes, bvh.nodes.size() * sizeof(Bvh2Node));
  EXPECT_GE(s.build_seconds, 0.0);
}

TEST(MedianBuilder, SingleTriangleIsOneLeaf) {
  Scene s;
  s.add_triangle({0, 0, 0}, {1, 0, 0}, {0, 1, 0});
  const Mesh mesh = s.mesh();
  const Bvh2 bvh = build_median_tree(mesh, 1, 1);
  ASSERT_EQ(bvh.nodes.size(), 1u);
  EXPECT_TRUE(bvh.nodes[0].is_leaf());
  EXPECT_EQ(bvh.validate(1, triangle_boxes(mesh)), "");
  EXPECT_EQ(bvh.depth(), 1u);
}

// validate() must be able to fail, or the tests above prove nothing.
TEST(Bvh2Validate, DetectsCorruption) {
  const Mesh mesh = random_soup(200, 9).mesh();
  const auto boxes = triangle_boxes(mesh);
  const std::size_t n = mesh.triangle_count();
  const Bvh2 good = build_median_tree(mesh, 4, 1);
  ASSERT_EQ(good.validate(n, boxes), "");
  ASSERT_FALSE(good.nodes[0].is_leaf());

  auto expect_invalid = [&](const char* what, auto corrupt, std::size_t count, const char* needle) {
    Bvh2 bad = good;
    corrupt(bad);
    const std::string msg = bad.validate(count, boxes);
    EXPECT_NE(msg, "") << what;
    EXPECT_NE(msg.find(needle), std::string::npos) << what << ": " << msg;
  };
  // Index of the first leaf and of the root's second child.
  std::size_t first_leaf = 0;
  while (!good.nodes[first_leaf].is_leaf()) ++first_leaf;
  const std::uint32_t right = good.nodes[0].index;

  expect_invalid("duplicate prim", [](Bvh2& b) { b.prim_ids[1] = b.prim_ids[0]; }, n, "twice");
  expect_invalid("prim out of range", [&](Bvh2& b) { b.prim_ids[2] = std::uint32_t(n + 3); }, n,
                 "out of range");
  expect_invalid("one prim too many expected", [](Bvh2&) {}, n + 1, "not referenced");
  expect_invalid("child box outside the parent",
                 [&](Bvh2& b) { b.nodes[right].box.hi.x = b.nodes[0].box.hi.x + 1.0f; }, n,
                 "not inside parent");
  expect_invalid("leaf box too small",
                 [&](Bvh2& b) {
                   Aabb& box = b.nodes[first_leaf].box;
                   box.hi.y = box.lo.y;  // collapse the leaf box to a plane
                 },
                 n, "does not contain");
  expect_invalid("child index out of range",
                 [&](Bvh2& b) { b.nodes[0].index = std::uint32_t(b.nodes.size() + 5); }, n,
                 "bad child");
  expect_invalid("child index pointing back",
                 [&](Bvh2& b) { b.nodes[right].index = 0, b.nodes[right].count = 0; }, n,
                 "bad child");
  expect_invalid("leaf range past prim_ids",
                 [&](Bvh2& b) { b.nodes[first_leaf].index = std::uint32_t(b.prim_ids.size()); }, n,
                 "past prim_ids");
  expect_invalid("unreachable node",
                 [&](Bvh2& b) { b.nodes.push_back(b.nodes[first_leaf]); }, n, "unreachable");
  expect_invalid("no nodes", [](Bvh2& b) { b.nodes.clear(); }, n, "no nodes");
}

}  // namespace
}  // namespace hitscan::test
