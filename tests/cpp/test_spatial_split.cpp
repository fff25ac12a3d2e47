// The spatial-split builder (bvh2.sbvh): the triangle clipping that gives each reference its
// box, the tree invariants with duplicated references (every triangle covered by the boxes
// of the leaves that reference it), the reference budget, determinism, the binned tree when
// no reference may be added, lower SAH and EPO on the architectural scenes, and rays aimed
// exactly at the cuts, which must hit as naive does.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <string>
#include <vector>

#include "builders/binned_sah.hpp"
#include "builders/spatial_split.hpp"
#include "expect_hits.hpp"
#include "metrics/tree_quality.hpp"
#include "parallel/thread_pool.hpp"
#include "same_tree.hpp"
#include "scenes.hpp"

namespace hitscan::test {
namespace {

SpatialSplitConfig config_with(float alpha, float budget, std::uint32_t leaf, unsigned threads) {
  SpatialSplitConfig c;
  c.alpha = alpha;
  c.reference_budget = budget;
  c.max_leaf_size = leaf;
  c.threads = threads;
  return c;
}

Bvh2 build_sbvh(const Mesh& mesh, const SpatialSplitConfig& config) {
  std::vector<PrimRef> refs = make_prim_refs(triangle_boxes(mesh));
  return build_spatial_split(refs, make_triangles(mesh), config, ThreadPool::global());
}

bool inside(const Aabb& b, Vec3f p) {
  return b.lo.x <= p.x && p.x <= b.hi.x && b.lo.y <= p.y && p.y <= b.hi.y && b.lo.z <= p.z &&
         p.z <= b.hi.z;
}

/// Every leaf box that references each triangle.
std::vector<std::vector<Aabb>> leaf_boxes_by_triangle(const Bvh2& bvh, std::size_t triangles) {
  std::vector<std::vector<Aabb>> out(triangles);
  for (const Bvh2Node& n : bvh.nodes)
    if (n.is_leaf())
      for (std::uint32_t k = n.index; k < n.index + n.count; ++k)
        out[bvh.prim_ids[k]].push_back(n.box);
  return out;
}

/// "" when points spread over every real triangle (its corners, edge points and inner points)
/// each lie in some leaf box that references the triangle: the cut references together still
/// cover the whole triangle, so no ray can slip between them.
std::string coverage(const Bvh2& bvh, const Mesh& mesh) {
  const std::vector<Triangle> tris = make_triangles(mesh);
  const auto boxes = leaf_boxes_by_triangle(bvh, tris.size());
  for (std::size_t i = 0; i < tris.size(); ++i) {
    if (mesh.is_degenerate(i)) continue;
    const Triangle& t = tris[i];
    for (int a = 0; a <= 8; ++a)
      for (int b = 0; a + b <= 8; ++b) {
        const float u = float(a) / 8, v = float(b) / 8;
        const Vec3f p = t.p0 * (1 - u - v) + t.p1 * u + t.p2 * v;
        if (std::none_of(boxes[i].begin(), boxes[i].end(),
                         [&](const Aabb& box) { return inside(box, p); }))
          return "triangle " + std::to_string(i) + " point (" + std::to_string(u) + ", " +
                 std::to_string(v) + ") is in no leaf box that references it";
      }
  }
  return "";
}

TEST(SplitTriangleBox, CutsTheTriangleNotItsBox) {
  const Triangle t{{0, 0, 0}, {2, 0, 0}, {0, 2, 0}};
  const Aabb box{{0, 0, 0}, {2, 2, 0}};
  Aabb left, right;
  split_triangle_box(t, box, 0, 1.0f, left, right);
  // Left of x = 1: the whole height; right of it: only up to y = 1 (the hypotenuse), which
  // the box split alone would not find.
  EXPECT_EQ(left.lo.x, 0.0f);
  EXPECT_EQ(left.hi.x, 1.0f);
  EXPECT_EQ(left.hi.y, 2.0f);
  EXPECT_EQ(right.lo.x, 1.0f);
  EXPECT_EQ(right.hi.x, 2.0f);
  EXPECT_GE(right.hi.y, 1.0f);  // padded outwards, never inwards
  EXPECT_LT(right.hi.y, 1.0001f);
  // Clipped to the reference's box: a part already cut off stays off.
  const Aabb lower{{0, 0, 0}, {2, 0.5f, 0}};
  split_triangle_box(t, lower, 0, 1.0f, left, right);
  EXPECT_EQ(left.hi.y, 0.5f);
  EXPECT_EQ(right.hi.y, 0.5f);
  EXPECT_EQ(right.hi.x, 2.0f);
}

TEST(SplitTriangleBox, NothingOnOneSide) {
  const Triangle t{{0, 0, 0}, {2, 0, 0}, {0, 2, 0}};
  Aabb left, right;
  split_triangle_box(t, {{0, 0, 0}, {2, 2, 0}}, 0, 3.0f, left, right);
  EXPECT_FALSE(left.empty());
  EXPECT_TRUE(right.empty());
  // A plane outside the reference's box: everything on one side.
  split_triangle_box(t, {{0, 0, 0}, {1, 1, 0}}, 0, 1.5f, left, right);
  EXPECT_EQ(left.hi.x, 1.0f);
  EXPECT_TRUE(right.empty());
  split_triangle_box(t, {{0, 0, 0}, {1, 1, 0}}, 0, -0.5f, left, right);
  EXPECT_TRUE(left.empty());
  EXPECT_EQ(right.lo.x, 0.0f);
}

TEST(SplitTriangleBox, DegenerateTriangleSplitsItsBox) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const Triangle t{{nan, nan, nan}, {nan, nan, nan}, {nan, nan, nan}};
  Aabb left, right;
  split_triangle_box(t, {{0, 0, 0}, {2, 2, 2}}, 1, 0.5f, left, right);
  EXPECT_EQ(left.hi.y, 0.5f);
  EXPECT_EQ(right.lo.y, 0.5f);
  EXPECT_EQ(right.hi.y, 2.0f);
}

TEST(SpatialSplit, ValidOnEveryGeneratorAndCoversEveryTriangle) {
  for (const Case& c : generator_cases()) {
    const Mesh mesh = c.scene.mesh();
    const auto boxes = triangle_boxes(mesh);
    for (float alpha : {0.0f, 1e-5f})
      for (std::uint32_t leaf : {1u, 4u})
        for (unsigned threads : {1u, 2u}) {
          SCOPED_TRACE(c.scene.name + " alpha " + std::to_string(alpha) + " leaf " +
                       std::to_string(leaf) + " threads " + std::to_string(threads));
          const Bvh2 bvh = build_sbvh(mesh, config_with(alpha, 2.0f, leaf, threads));
          ASSERT_EQ(bvh.validate(mesh.triangle_count(), boxes, References::duplicated), "");
          EXPECT_EQ(coverage(bvh, mesh), "");
          EXPECT_LE(bvh.depth(), bvh2_max_depth);
          EXPECT_LE(bvh.prim_ids.size(), 2 * mesh.triangle_count());
          for (const Bvh2Node& n : bvh.nodes)
            if (n.is_leaf()) {
              ASSERT_LE(n.count, leaf);
            }
        }
  }
}

TEST(SpatialSplit, SliversAreCutWithinTheBudget) {
  const Mesh mesh = slivers(2000, 3).mesh();
  const std::size_t n = mesh.triangle_count();
  std::size_t previous = n;
  for (float budget : {1.1f, 1.5f, 3.0f}) {
    SCOPED_TRACE("budget " + std::to_string(budget));
    const Bvh2 bvh = build_sbvh(mesh, config_with(0.0f, budget, 4, 0));
    EXPECT_LE(bvh.prim_ids.size(), std::size_t(double(n) * budget));
    EXPECT_GT(bvh.prim_ids.size(), previous);  // long slivers: cut wherever the budget allows
    previous = bvh.prim_ids.size();
    EXPECT_EQ(bvh.validate(n, triangle_boxes(mesh), References::duplicated), "");
    EXPECT_EQ(coverage(bvh, mesh), "");
  }
  // Without duplicated references the same tree fails the strict check (it can fail).
  const Bvh2 bvh = build_sbvh(mesh, config_with(0.0f, 2.0f, 4, 0));
  EXPECT_NE(bvh.validate(n, triangle_boxes(mesh)), "");
}

// With no room for extra references no spatial split can happen, and the object splits are
// the binned builder's: the very same tree.
TEST(SpatialSplit, BudgetOfOneIsTheBinnedTree) {
  for (const Case& c : generator_cases()) {
    SCOPED_TRACE(c.scene.name);
    const Mesh mesh = c.scene.mesh();
    std::vector<PrimRef> refs = make_prim_refs(triangle_boxes(mesh));
    // The spatial-split builder bins every node: compare with binned SAH without its sweep
    // of small nodes.
    BinnedSahConfig config{16, 1, 4, {}, 1};
    config.sweep_threshold = 0;
    const Bvh2 binned = build_binned_sah(refs, config, ThreadPool::global());
    EXPECT_TRUE(same_tree(build_sbvh(mesh, config_with(0.0f, 1.0f, 4, 1)), binned));
  }
}

TEST(SpatialSplit, SameTreeForAnyThreadCount) {
  const Mesh mesh = random_soup(20000, 5, 0.05f).mesh();
  const Bvh2 one = build_sbvh(mesh, config_with(0.0f, 2.0f, 4, 1));
  const Bvh2 two = build_sbvh(mesh, config_with(0.0f, 2.0f, 4, 2));
  const Bvh2 all = build_sbvh(mesh, config_with(0.0f, 2.0f, 4, 0));
  EXPECT_GT(one.prim_ids.size(), mesh.triangle_count());
  EXPECT_TRUE(same_tree(one, two));
  EXPECT_TRUE(same_tree(one, all));
}

// The rays most likely to slip through a cut: aimed exactly at the points where the cut
// planes cross the triangles (each leaf box face that lies inside its triangle's box).
TEST(SpatialSplit, RaysAimedAtTheCutsHitAsNaive) {
  const Scene scene = slivers(1000, 11);
  const Mesh mesh = scene.mesh();
  const std::vector<Triangle> tris = make_triangles(mesh);
  const Bvh2 bvh = build_sbvh(mesh, config_with(0.0f, 3.0f, 4, 1));
  const auto boxes = triangle_boxes(mesh);
  Rays rays;
  Rng rng(7);
  for (const Bvh2Node& n : bvh.nodes) {
    if (!n.is_leaf()) continue;
    for (std::uint32_t k = n.index; k < n.index + n.count; ++k) {
      const std::uint32_t id = bvh.prim_ids[k];
      const Triangle& t = tris[id];
      for (int axis = 0; axis < 3; ++axis)
        for (float plane : {n.box.lo[axis], n.box.hi[axis]}) {
          if (plane == boxes[id].lo[axis] || plane == boxes[id].hi[axis]) continue;  // not a cut
          // The segment where the plane crosses the triangle: from the edges that cross it.
          std::vector<Vec3f> ends;
          const Vec3f v[3] = {t.p0, t.p1, t.p2};
          for (int e = 0; e < 3; ++e) {
            const Vec3f a = v[e], b = v[(e + 1) % 3];
            if ((a[axis] - plane) * (b[axis] - plane) < 0)
              ends.push_back(a + (b - a) * ((plane - a[axis]) / (b[axis] - a[axis])));
          }
          if (ends.size() != 2) continue;
          for (float s : {0.0f, 0.25f, 0.5f, 0.75f, 1.0f}) {
            const Vec3f p = ends[0] + (ends[1] - ends[0]) * s;
            const Vec3f dir{rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1)};
            rays.add(p - dir * 3.0f, dir);
          }
        }
    }
  }
  ASSERT_GT(rays.size(), 1000u);
  BuildOptions reference;
  reference.structure = "naive";
  const Hits expected = intersect(Accel::build(mesh, reference), rays.view());
  for (const char* variant : {"bvh2.sbvh", "bvh8+bvh2.sbvh", "bvh4+bvh2.sbvh"}) {
    SCOPED_TRACE(variant);
    BuildOptions o = variant_options(variant, 1);
    o.spatial_alpha = 0.0f;
    o.reference_budget = 3.0f;
    const Accel accel = Accel::build(mesh, o);
    EXPECT_GT(accel.stats().extra.at("references_per_triangle"), 1.05);  // measured 1.08-1.10
    EXPECT_TRUE(hits_match(mesh, rays.view(), expected, intersect(accel, rays.view())));
    EXPECT_TRUE(occluded_match(rays.view(), expected, occluded(accel, rays.view())));
  }
}

TEST(SpatialSplit, LowerSahAndEpoOnArchitecture) {
  const auto path = shared_scene_path("sibenik.ply");
  if (!path) GTEST_SKIP() << "shared scenes not present at " << HITSCAN_SHARED_SCENES_DIR;
  const Mesh mesh = load_ply(*path).mesh();
  std::vector<PrimRef> refs = make_prim_refs(triangle_boxes(mesh));
  const Bvh2 binned = build_binned_sah(refs, {16, 1, 4, {}, 0}, ThreadPool::global());
  const Bvh2 sbvh = build_sbvh(mesh, config_with(1e-5f, 2.0f, 4, 0));
  EXPECT_EQ(sbvh.validate(mesh.triangle_count(), triangle_boxes(mesh), References::duplicated), "");
  // Measured: SAH 47.1 -> 43.1, EPO 4.2 -> 1.5, 1.27 references per triangle.
  EXPECT_LT(sah_cost(sbvh, {}), 0.95 * sah_cost(binned, {}));
  const auto leaf_tris = [&](const Bvh2& b) {
    const std::vector<Triangle> tris = make_triangles(mesh);
    std::vector<Triangle> out;
    for (std::uint32_t id : b.prim_ids) out.push_back(tris[id]);
    return out;
  };
  const double epo_binned = end_point_overlap(binned, leaf_tris(binned), {}, ThreadPool::global(), 0);
  const double epo_sbvh = end_point_overlap(sbvh, leaf_tris(sbvh), {}, ThreadPool::global(), 0);
  EXPECT_LT(epo_sbvh, 0.6 * epo_binned);
}

}  // namespace
}  // namespace hitscan::test
