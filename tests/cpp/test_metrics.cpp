// Tree-quality metrics (metrics/tree_quality.hpp) against values worked out by hand: the SAH
// cost (MacDonald and Booth 1990) and EPO (Aila, Karras and Laine 2013) of hand-built trees over
// 2 to 5 hand-placed triangles, clipped_area on hand cases, tree_shape on a known tree; the
// scaling of the SAH cost with its constants; EPO's pruned traversal against a brute-force sum;
// and the figures Accel::stats() reports against the same metrics of the same builder's tree.
//
// Notation in the comments: HA(box) = half the surface area, ex*ey + ey*ez + ez*ex, which is
// what Aabb::half_area() returns and what both metrics use (only ratios of areas matter).
//   SAH  = (Cn * sum_inner HA(n) + Ct * sum_leaves HA(n) * count(n)) / HA(root)
//   EPO  = sum_n C(n) * area(triangles not below n, clipped to box(n)) / total triangle area,
//          C(n) = Cn for inner nodes, Ct * count(n) for leaves.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "builders/binned_sah.hpp"
#include "builders/cost_model.hpp"
#include "builders/prim_ref.hpp"
#include "builders/sweep_sah.hpp"
#include "geometry/aabb.hpp"
#include "geometry/triangle.hpp"
#include "hitscan/accel.hpp"
#include "layouts/bvh2.hpp"
#include "metrics/tree_quality.hpp"
#include "parallel/thread_pool.hpp"
#include "scenes.hpp"
#include "hand_tree.hpp"

namespace hitscan::test {
namespace {

::testing::AssertionResult near_rel(double got, double want, double rel = 1e-6) {
  const double err = std::abs(got - want);
  if (err <= rel * std::abs(want) || (want == 0 && err <= 1e-12))
    return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "got " << got << ", expected " << want
                                       << " (relative error " << err / std::abs(want) << ")";
}

Shape L(std::vector<std::uint32_t> prims) { return leaf(std::move(prims)); }
Shape N(Shape a, Shape b) { return inner(std::move(a), std::move(b)); }

Aabb box_of(const Triangle& t) {
  Aabb b;
  b.extend(t.p0), b.extend(t.p1), b.extend(t.p2);
  return b;
}

// A Bvh2 in the layout the builders produce (depth first, left child at parent + 1), each
// node's box the union of its triangles' boxes.
struct HandTree {
  std::vector<Triangle> tris;  // by prim id
  Bvh2 bvh;

  HandTree(std::vector<Triangle> t, const Shape& shape)
      : tris(std::move(t)), bvh(hand_tree(shape, boxes())) {}

  std::vector<Triangle> leaf_tris() const {
    std::vector<Triangle> out;
    for (std::uint32_t id : bvh.prim_ids) out.push_back(tris[id]);
    return out;
  }
  std::vector<Aabb> boxes() const {
    std::vector<Aabb> out;
    for (const Triangle& t : tris) out.push_back(box_of(t));
    return out;
  }
  double epo(SahCosts costs, unsigned threads = 1) const {
    const std::vector<Triangle> lt = leaf_tris();
    return end_point_overlap(bvh, lt, costs, ThreadPool::global(), threads);
  }
};

// ---- Design A: three disjoint, well separated triangles ---------------------------------
//   T0 (0,0,0) (1,0,0) (0,1,1)  box [0,1]x[0,1]x[0,1]  HA = 1+1+1 = 3
//   T1 (2,0,0) (3,0,0) (2,2,1)  box [2,3]x[0,2]x[0,1]  HA = 1*2+2*1+1*1 = 5
//   T2 (0,4,0) (1,4,0) (0,5,2)  box [0,1]x[4,5]x[0,2]  HA = 1*1+1*2+2*1 = 5
//   root [0,3]x[0,5]x[0,2]  HA = 15+10+6 = 31;  {T0,T1}: [0,3]x[0,2]x[0,1]  HA = 6+2+3 = 11
std::vector<Triangle> design_a() {
  return {{{0, 0, 0}, {1, 0, 0}, {0, 1, 1}},
          {{2, 0, 0}, {3, 0, 0}, {2, 2, 1}},
          {{0, 4, 0}, {1, 4, 0}, {0, 5, 2}}};
}

// ---- Design D: a big triangle crossing the box of two small ones ------------------------
//   T0 (0,0,0) (2,0,0) (0,2,0)                 area 2    box [0,2]x[0,2]x{0}         HA 4
//   T1 (.5,.5,1) (1.5,.5,1) (.5,1.5,1)         area 0.5  box [.5,1.5]^2 x {1}        HA 1
//   T2 (.5,.5,-1) (1.5,.5,-1) (.5,1.5,-1)      area 0.5  box [.5,1.5]^2 x {-1}       HA 1
//   T3 (4,0,0) (6,0,0) (4,2,0)                 area 2    box [4,6]x[0,2]x{0}         HA 4
//   T4 (4.5,.5,-1) (5.5,.5,1) (4.5,1.5,1)      area |(1,0,2)x(0,1,2)|/2 = |(-2,-2,1)|/2 = 1.5
//                                              box [4.5,5.5]x[.5,1.5]x[-1,1]  HA 1+2+2 = 5
//   {T1,T2}: [.5,1.5]^2 x [-1,1]  HA 1+2+2 = 5;   {T0,T1,T2}: [0,2]^2 x [-1,1]  HA 12
//   {T3,T4}: [4,6]x[0,2]x[-1,1]   HA 12;          all five: [0,6]x[0,2]x[-1,1]  HA 12+4+12 = 28
// Clipped areas (each triangle lies in one plane, so the clip is a 2D polygon):
//   T0 in box {T1,T2}: the square [.5,1.5]^2 of z = 0 cut by x + y <= 2 on its diagonal: 0.5
//   T3 in box(T4):    the square [4.5,5.5]x[.5,1.5] cut by (x-4) + y <= 2 on its diagonal: 0.5
//   T4 in box(T3) (the plane z = 0): a segment, area 0; every other pair is disjoint.
std::vector<Triangle> design_d() {
  return {{{0, 0, 0}, {2, 0, 0}, {0, 2, 0}},
          {{0.5f, 0.5f, 1}, {1.5f, 0.5f, 1}, {0.5f, 1.5f, 1}},
          {{0.5f, 0.5f, -1}, {1.5f, 0.5f, -1}, {0.5f, 1.5f, -1}},
          {{4, 0, 0}, {6, 0, 0}, {4, 2, 0}},
          {{4.5f, 0.5f, -1}, {5.5f, 0.5f, 1}, {4.5f, 1.5f, 1}}};
}
std::vector<Triangle> first(std::vector<Triangle> t, std::size_t n) {
  t.resize(n);
  return t;
}

TEST(SahCost, HandTreesOfThreeTriangles) {
  const SahCosts unit{1, 1};
  {
    // ((T0, T1), T2): inner HA 31 + 11, leaves 3*1 + 5*1 + 5*1.
    // SAH = (42 Cn + 13 Ct) / 31
    const HandTree t(design_a(), N(N(L({0}), L({1})), L({2})));
    ASSERT_EQ(t.bvh.validate(3, t.boxes()), "");
    EXPECT_TRUE(near_rel(sah_cost(t.bvh, unit), 55.0 / 31));
    EXPECT_TRUE(near_rel(sah_cost(t.bvh, {0.5f, 3.0f}), (42 * 0.5 + 13 * 3.0) / 31));
    EXPECT_TRUE(near_rel(sah_cost(t.bvh, {2.0f, 0.25f}), (42 * 2.0 + 13 * 0.25) / 31));
  }
  {
    // ({T0, T1}, T2): inner HA 31, leaves 11*2 + 5*1. SAH = (31 Cn + 27 Ct) / 31
    const HandTree t(design_a(), N(L({0, 1}), L({2})));
    ASSERT_EQ(t.bvh.validate(3, t.boxes()), "");
    EXPECT_TRUE(near_rel(sah_cost(t.bvh, unit), 58.0 / 31));
    EXPECT_TRUE(near_rel(sah_cost(t.bvh, {3.0f, 1.0f}), (31 * 3.0 + 27) / 31));
  }
  {
    // One leaf of three: 31 * 3 / 31 = 3 Ct, whatever Cn.
    const HandTree t(design_a(), L({0, 1, 2}));
    EXPECT_TRUE(near_rel(sah_cost(t.bvh, unit), 3.0));
    EXPECT_TRUE(near_rel(sah_cost(t.bvh, {7.0f, 2.0f}), 6.0));
  }
  {
    // Design D's first three: (T0, {T1, T2}): inner 12, leaves 4*1 + 5*2.
    // SAH = (12 Cn + 14 Ct) / 12
    const HandTree t(first(design_d(), 3), N(L({0}), L({1, 2})));
    ASSERT_EQ(t.bvh.validate(3, t.boxes()), "");
    EXPECT_TRUE(near_rel(sah_cost(t.bvh, unit), 26.0 / 12));
    // (T0, (T1, T2)): inner 12 + 5, leaves 4 + 1 + 1. SAH = (17 Cn + 6 Ct) / 12
    const HandTree u(first(design_d(), 3), N(L({0}), N(L({1}), L({2}))));
    ASSERT_EQ(u.bvh.validate(3, u.boxes()), "");
    EXPECT_TRUE(near_rel(sah_cost(u.bvh, unit), 23.0 / 12));
    EXPECT_TRUE(near_rel(sah_cost(u.bvh, {1.0f, 4.0f}), (17 + 24.0) / 12));
  }
}

TEST(SahCost, HandTreesOfTwoAndFiveTriangles) {
  const SahCosts unit{1, 1};
  {
    // (T0, T3) of design D: root [0,6]x[0,2]x{0}, HA 12; leaves 4 + 4. SAH = (12 Cn + 8 Ct)/12
    const HandTree t({design_d()[0], design_d()[3]}, N(L({0}), L({1})));
    ASSERT_EQ(t.bvh.validate(2, t.boxes()), "");
    EXPECT_TRUE(near_rel(sah_cost(t.bvh, unit), 20.0 / 12));
    EXPECT_TRUE(near_rel(sah_cost(t.bvh, {1.0f, 0.5f}), 16.0 / 12));
  }
  {
    // ((T0, {T1,T2}), (T3, T4)): inner 28 + 12 + 12, leaves 4 + 5*2 + 4 + 5.
    // SAH = (52 Cn + 23 Ct) / 28
    const HandTree t(design_d(), N(N(L({0}), L({1, 2})), N(L({3}), L({4}))));
    ASSERT_EQ(t.bvh.validate(5, t.boxes()), "");
    EXPECT_TRUE(near_rel(sah_cost(t.bvh, unit), 75.0 / 28));
    EXPECT_TRUE(near_rel(sah_cost(t.bvh, {0.25f, 2.0f}), (52 * 0.25 + 46) / 28));
  }
  {
    // ((T0, {T1,T2}), {T3,T4}): inner 28 + 12, leaves 4 + 5*2 + 12*2. SAH = (40 Cn + 38 Ct)/28
    const HandTree t(design_d(), N(N(L({0}), L({1, 2})), L({3, 4})));
    ASSERT_EQ(t.bvh.validate(5, t.boxes()), "");
    EXPECT_TRUE(near_rel(sah_cost(t.bvh, unit), 78.0 / 28));
  }
}

TEST(SahCost, ScalesWithItsConstants) {
  // Hand trees and a built tree: doubling both constants doubles the cost; Ct = 0 leaves the
  // inner areas over the root's; Cn = 0 leaves the leaf areas times counts.
  const HandTree hand(design_d(), N(N(L({0}), L({1, 2})), N(L({3}), L({4}))));
  EXPECT_TRUE(near_rel(sah_cost(hand.bvh, {0.0f, 1.0f}), 23.0 / 28));
  EXPECT_TRUE(near_rel(sah_cost(hand.bvh, {1.0f, 0.0f}), 52.0 / 28));

  const Mesh mesh = random_soup(500, 3).mesh();
  std::vector<PrimRef> refs = make_prim_refs(triangle_boxes(mesh));
  const Bvh2 built = build_binned_sah(refs, {16, 1, 4, {}, 1}, ThreadPool::global());
  auto half_area = [](const Aabb& b) {  // in double, as sah_cost computes it
    const double x = double(b.hi.x) - b.lo.x, y = double(b.hi.y) - b.lo.y,
                 z = double(b.hi.z) - b.lo.z;
    return x * y + y * z + z * x;
  };
  double inner = 0, leaves = 0;
  for (const Bvh2Node& n : built.nodes) {
    if (n.is_leaf()) leaves += half_area(n.box) * n.count;
    else inner += half_area(n.box);
  }
  const double root = half_area(built.nodes[0].box);
  for (const Bvh2* b : {&hand.bvh, &built}) {
    for (SahCosts c : {SahCosts{1, 1}, SahCosts{0.3f, 1.7f}, SahCosts{4, 0.5f}}) {
      EXPECT_TRUE(near_rel(sah_cost(*b, {2 * c.node, 2 * c.triangle}), 2 * sah_cost(*b, c), 1e-12));
      EXPECT_TRUE(near_rel(sah_cost(*b, c), sah_cost(*b, {c.node, 0}) + sah_cost(*b, {0, c.triangle}),
                           1e-12));
    }
  }
  EXPECT_TRUE(near_rel(sah_cost(built, {1, 0}), inner / root, 1e-9));
  EXPECT_TRUE(near_rel(sah_cost(built, {0, 1}), leaves / root, 1e-9));
  EXPECT_TRUE(near_rel(sah_cost(built, {2.5f, 0}), 2.5 * inner / root, 1e-9));
}

// ---- clipped_area ---------------------------------------------------------------------

Aabb box(Vec3f lo, Vec3f hi) { return {lo, hi}; }

TEST(ClippedArea, HandCases) {
  const Triangle unit{{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};  // area 0.5 in z = 0
  // Fully inside.
  EXPECT_TRUE(near_rel(clipped_area(unit, box({-1, -1, -1}, {2, 2, 2})), 0.5));
  // Fully outside (beyond one plane, and beside the box diagonally).
  EXPECT_EQ(clipped_area(unit, box({5, 5, 5}, {6, 6, 6})), 0.0);
  EXPECT_EQ(clipped_area(unit, box({0.6f, 0.6f, -1}, {2, 2, 1})), 0.0);  // x + y > 1 there
  EXPECT_EQ(clipped_area(unit, box({-1, -1, 0.5f}, {2, 2, 1})), 0.0);   // above its plane
  // An empty box.
  EXPECT_EQ(clipped_area(unit, Aabb{}), 0.0);
  // Lying in a face of the box, from either side: the closed box holds all of it.
  EXPECT_TRUE(near_rel(clipped_area(unit, box({0, 0, 0}, {1, 1, 1})), 0.5));
  EXPECT_TRUE(near_rel(clipped_area(unit, box({0, 0, -1}, {1, 1, 0})), 0.5));
  EXPECT_TRUE(near_rel(clipped_area(unit, box({-1, -1, 0}, {2, 2, 0})), 0.5));  // flat box

  // Half cut by a plane of symmetry: (-1,0,0) (1,0,0) (0,1,0), area 1, kept x >= 0: 0.5.
  const Triangle iso{{-1, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  EXPECT_TRUE(near_rel(clipped_area(iso, box({0, -5, -5}, {5, 5, 5})), 0.5));
  EXPECT_TRUE(near_rel(clipped_area(iso, box({-5, -5, -5}, {0, 5, 5})), 0.5));
  // Tilted out of every axis plane: (-1,0,0) (1,0,0) (0,1,1): |(2,0,0) x (1,1,1)| / 2 =
  // |(0,-2,2)| / 2 = sqrt 2; the plane x = 0 still halves it.
  const Triangle tilted{{-1, 0, 0}, {1, 0, 0}, {0, 1, 1}};
  EXPECT_TRUE(near_rel(clipped_area(tilted, box({-5, -5, -5}, {5, 5, 5})), std::sqrt(2.0)));
  EXPECT_TRUE(near_rel(clipped_area(tilted, box({0, -5, -5}, {5, 5, 5})), std::sqrt(2.0) / 2));

  // Corner cut: (0,0,0) (2,0,0) (0,2,0), area 2, kept x >= 1: the corner (1,0) (2,0) (1,1),
  // area 0.5; kept x <= 1: the rest, 1.5.
  const Triangle big{{0, 0, 0}, {2, 0, 0}, {0, 2, 0}};
  EXPECT_TRUE(near_rel(clipped_area(big, box({1, -1, -1}, {3, 3, 1})), 0.5));
  EXPECT_TRUE(near_rel(clipped_area(big, box({-1, -1, -1}, {1, 3, 1})), 1.5));
  // A box corner inside the triangle: the unit square [0,1]^2 lies inside x + y <= 2: 1;
  // [.5,1.5]^2 is halved by the edge x + y = 2 through two of its corners: 0.5.
  EXPECT_TRUE(near_rel(clipped_area(big, box({-1, -1, -1}, {1, 1, 1})), 1.0));
  EXPECT_TRUE(near_rel(clipped_area(big, box({0.5f, 0.5f, -1}, {1.5f, 1.5f, 1})), 0.5));
  // Corner of a 3D triangle cut by one plane: (1,0,0) (0,1,0) (0,0,1), area sqrt(3)/2, kept
  // x >= 0.5: a similar triangle of half the size, area sqrt(3)/8.
  const Triangle diag{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  EXPECT_TRUE(near_rel(clipped_area(diag, box({0.5f, -1, -1}, {2, 2, 2})), std::sqrt(3.0) / 8));
  EXPECT_TRUE(near_rel(clipped_area(diag, box({-1, -1, -1}, {2, 2, 2})), std::sqrt(3.0) / 2));
  // All six planes cut: the plane z = x through (-10,-10,-10) (10,-10,10) (0,10,0) meets the
  // cube [-1,1]^3 in the parallelogram over the square [-1,1]^2 (inside the triangle's xy
  // projection): area 4 * sqrt 2.
  const Triangle slanted{{-10, -10, -10}, {10, -10, 10}, {0, 10, 0}};
  EXPECT_TRUE(near_rel(clipped_area(slanted, box({-1, -1, -1}, {1, 1, 1})), 4 * std::sqrt(2.0)));
  // Only an edge or a vertex touches the box: zero area.
  EXPECT_TRUE(near_rel(clipped_area(big, box({2, 0, -1}, {3, 1, 1})), 0.0));
  EXPECT_TRUE(near_rel(clipped_area(unit, box({-1, -1, -1}, {0, 0, 1})), 0.0));
}

// ---- EPO -------------------------------------------------------------------------------

TEST(EndPointOverlap, HandTrees) {
  const SahCosts unit{1, 1};
  {
    // Design A, each triangle in its own leaf: no box holds any part of a foreign triangle
    // (checked pair by pair in design_a's comment), so EPO = 0 for any constants.
    const HandTree t(design_a(), N(N(L({0}), L({1})), L({2})));
    EXPECT_EQ(t.epo(unit), 0.0);
    EXPECT_EQ(t.epo({5, 3}), 0.0);
  }
  {
    // (T0, {T1,T2}) of design D: only leaf {T1,T2} (C = 2 Ct) holds a foreign part, 0.5 of
    // T0. Total area 2 + 0.5 + 0.5 = 3. EPO = 2 Ct * 0.5 / 3 = Ct / 3.
    const HandTree t(first(design_d(), 3), N(L({0}), L({1, 2})));
    EXPECT_TRUE(near_rel(t.epo(unit), 1.0 / 3));
    EXPECT_TRUE(near_rel(t.epo({9, 1.5f}), 1.5 / 3));
  }
  {
    // (T0, (T1, T2)): now the inner node {T1,T2} (C = Cn) holds it, and the flat leaves of T1
    // and T2 (planes z = +-1) hold nothing of T0. EPO = Cn * 0.5 / 3 = Cn / 6.
    const HandTree t(first(design_d(), 3), N(L({0}), N(L({1}), L({2}))));
    EXPECT_TRUE(near_rel(t.epo(unit), 1.0 / 6));
    EXPECT_TRUE(near_rel(t.epo({3, 1}), 3.0 / 6));
    EXPECT_TRUE(near_rel(t.epo({0, 1}), 0.0));
  }
  {
    // Five triangles, ((T0, {T1,T2}), (T3, T4)): leaf {T1,T2} holds 0.5 of T0 (C = 2 Ct),
    // leaf T4 holds 0.5 of T3 (C = Ct), leaf T3 holds a segment of T4 (0). Total area
    // 2 + .5 + .5 + 2 + 1.5 = 6.5. EPO = (2 Ct * 0.5 + Ct * 0.5) / 6.5 = 3 Ct / 13.
    const HandTree t(design_d(), N(N(L({0}), L({1, 2})), N(L({3}), L({4}))));
    EXPECT_TRUE(near_rel(t.epo(unit), 3.0 / 13));
    EXPECT_TRUE(near_rel(t.epo({1, 2}), 6.0 / 13));
  }
  {
    // ((T0, {T1,T2}), {T3,T4}): T3 and T4 share a leaf, so only leaf {T1,T2} counts:
    // EPO = 2 Ct * 0.5 / 6.5 = 2 Ct / 13.
    const HandTree t(design_d(), N(N(L({0}), L({1, 2})), L({3, 4})));
    EXPECT_TRUE(near_rel(t.epo(unit), 2.0 / 13));
  }
  {
    // Two triangles, each in its own leaf, boxes overlapping: T0 of design D and T4 moved
    // to x in [.5, 1.5]: (.5,.5,-1) (1.5,.5,1) (.5,1.5,1), area 1.5, box [.5,1.5]^2x[-1,1].
    // Leaf T4 holds the half square 0.5 of T0; leaf T0 (plane z = 0) a segment of T4.
    // Root HA: [0,2]^2x[-1,1] = 12. EPO = Ct * 0.5 / 3.5 = 1/7.
    const HandTree t({design_d()[0], {{0.5f, 0.5f, -1}, {1.5f, 0.5f, 1}, {0.5f, 1.5f, 1}}},
                     N(L({0}), L({1})));
    ASSERT_EQ(t.bvh.validate(2, t.boxes()), "");
    EXPECT_TRUE(near_rel(t.epo(unit), 1.0 / 7));
    EXPECT_GT(t.epo(unit), 0.0);
  }
}

TEST(EndPointOverlap, ZeroForASingleLeafAndForSeparatedLeaves) {
  // Everything in one leaf: no triangle is ever outside the node it lies in.
  const HandTree one(design_d(), L({0, 1, 2, 3, 4}));
  EXPECT_EQ(one.epo({1, 1}), 0.0);
  const HandTree single({design_d()[4]}, L({0}));
  EXPECT_EQ(single.epo({1, 1}), 0.0);

  // 64 triangles on a 4x4x4 lattice of spacing 2, each inside its own unit cell, built by the
  // SAH builders with one triangle per leaf: the boxes of any subtree cover only its cells.
  std::vector<Triangle> tris;
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j)
      for (int k = 0; k < 4; ++k) {
        const Vec3f o{2.0f * float(i), 2.0f * float(j), 2.0f * float(k)};
        tris.push_back({o, o + Vec3f{0.8f, 0.1f, 0.3f}, o + Vec3f{0.2f, 0.9f, 0.7f}});
      }
  std::vector<Aabb> boxes;
  for (const Triangle& t : tris) boxes.push_back(box_of(t));
  for (int builder = 0; builder < 2; ++builder) {
    std::vector<PrimRef> refs = make_prim_refs(boxes);
    const Bvh2 bvh = builder == 0 ? build_sweep_sah(refs, {1, 1, {}, 1}, ThreadPool::global())
                                  : build_binned_sah(refs, {16, 1, 1, {}, 1}, ThreadPool::global());
    ASSERT_EQ(bvh.validate(tris.size(), boxes), "");
    std::vector<Triangle> leaf_tris;
    for (std::uint32_t id : bvh.prim_ids) leaf_tris.push_back(tris[id]);
    EXPECT_EQ(end_point_overlap(bvh, leaf_tris, {1, 1}, ThreadPool::global(), 1), 0.0);
  }
}

// Brute force over every (node, foreign triangle) pair, without the pruning of the metric
// (which skips a subtree whose box holds nothing of a triangle).
double brute_force_epo(const Bvh2& bvh, const std::vector<Triangle>& leaf_tris, SahCosts c) {
  // Range of prim_ids positions below each node.
  std::vector<std::pair<std::uint32_t, std::uint32_t>> range(bvh.nodes.size());
  std::function<std::pair<std::uint32_t, std::uint32_t>(std::uint32_t)> walk = [&](std::uint32_t i) {
    const Bvh2Node& n = bvh.nodes[i];
    if (n.is_leaf()) return range[i] = {n.index, n.index + n.count};
    const auto a = walk(i + 1), b = walk(n.index);
    return range[i] = {std::min(a.first, b.first), std::max(a.second, b.second)};
  };
  walk(0);
  double sum = 0, total = 0;
  for (const Triangle& t : leaf_tris) {
    const Vec3f u = t.p1 - t.p0, v = t.p2 - t.p0;
    const double x = double(u.y) * v.z - double(u.z) * v.y, y = double(u.z) * v.x - double(u.x) * v.z,
                 z = double(u.x) * v.y - double(u.y) * v.x;
    total += 0.5 * std::sqrt(x * x + y * y + z * z);
  }
  for (std::size_t i = 0; i < bvh.nodes.size(); ++i) {
    const Bvh2Node& n = bvh.nodes[i];
    const double weight = n.is_leaf() ? double(c.triangle) * n.count : double(c.node);
    for (std::uint32_t k = 0; k < leaf_tris.size(); ++k) {
      if (range[i].first <= k && k < range[i].second) continue;
      sum += weight * clipped_area(leaf_tris[k], n.box);
    }
  }
  return sum / total;
}

TEST(EndPointOverlap, MatchesBruteForceOnBuiltTrees) {
  // Heavily overlapping soups: EPO well above 0.
  for (std::uint64_t seed : {21u, 22u}) {
    const Mesh mesh = random_soup(300, seed, 0.3f).mesh();
    const std::vector<Triangle> tris = make_triangles(mesh);
    for (int builder = 0; builder < 2; ++builder) {
      SCOPED_TRACE("seed " + std::to_string(seed) + (builder == 0 ? " sweep" : " binned"));
      std::vector<PrimRef> refs = make_prim_refs(triangle_boxes(mesh));
      const Bvh2 bvh = builder == 0 ? build_sweep_sah(refs, {1, 4, {}, 1}, ThreadPool::global())
                                    : build_binned_sah(refs, {8, 1, 4, {}, 1}, ThreadPool::global());
      std::vector<Triangle> leaf_tris;
      for (std::uint32_t id : bvh.prim_ids) leaf_tris.push_back(tris[id]);
      for (SahCosts c : {SahCosts{1, 1}, SahCosts{2, 0.5f}}) {
        const double got = end_point_overlap(bvh, leaf_tris, c, ThreadPool::global(), 1);
        EXPECT_GT(got, 0.0);
        // The metric sums triangle areas from float cross products, this in double: they
        // agree to ~1e-9; a pruning mistake would drop whole triangles (~1/300 of the sum).
        EXPECT_TRUE(near_rel(got, brute_force_epo(bvh, leaf_tris, c), 1e-6));
      }
    }
  }
}

TEST(EndPointOverlap, SameForEveryThreadCount) {
  // Several of the metric's 1024-triangle chunks, so that threads really split the work.
  const Mesh mesh = random_soup(6000, 23, 0.1f).mesh();
  const std::vector<Triangle> tris = make_triangles(mesh);
  std::vector<PrimRef> refs = make_prim_refs(triangle_boxes(mesh));
  const Bvh2 bvh = build_binned_sah(refs, {16, 1, 4, {}, 1}, ThreadPool::global());
  std::vector<Triangle> leaf_tris;
  for (std::uint32_t id : bvh.prim_ids) leaf_tris.push_back(tris[id]);
  const double one = end_point_overlap(bvh, leaf_tris, {1, 1}, ThreadPool::global(), 1);
  EXPECT_GT(one, 0.0);
  EXPECT_EQ(one, end_point_overlap(bvh, leaf_tris, {1, 1}, ThreadPool::global(), 0));
  EXPECT_EQ(one, end_point_overlap(bvh, leaf_tris, {1, 1}, ThreadPool::global(), 2));
  EXPECT_EQ(one, end_point_overlap(bvh, leaf_tris, {1, 1}, ThreadPool::global(), 7));
}

// SAH cost and EPO are ratios of areas: scaling the whole scene by s leaves them unchanged.
// Powers of two scale float coordinates exactly, so the hand values must hold at every scale.
std::vector<Triangle> scaled(std::vector<Triangle> tris, float s) {
  for (Triangle& t : tris) t = {t.p0 * s, t.p1 * s, t.p2 * s};
  return tris;
}

TEST(TreeMetrics, ScaleInvariant) {
  const Shape shape = N(N(L({0}), L({1, 2})), N(L({3}), L({4})));
  for (int k : {-30, -10, 0, 10, 30}) {
    SCOPED_TRACE("scale 2^" + std::to_string(k));
    const HandTree t(scaled(design_d(), std::ldexp(1.0f, k)), shape);
    ASSERT_EQ(t.bvh.validate(5, t.boxes()), "");
    EXPECT_TRUE(near_rel(sah_cost(t.bvh, {1, 1}), 75.0 / 28));  // see HandTreesOfTwoAndFive
    EXPECT_TRUE(near_rel(t.epo({1, 1}), 3.0 / 13));             // see EndPointOverlap.HandTrees
  }
}

// The metrics stay scale invariant at magnitudes that Mesh accepts (any finite float32): a
// float cross product or half area would overflow past ~1e19 (here scale 2^40 and 2^62) or
// underflow below ~1e-19 (2^-40), giving EPO = 0 or a NaN SAH cost; the areas are in double.
TEST(TreeMetrics, ScaleInvariantAtExtremeMagnitudes) {
  const Shape shape = N(N(L({0}), L({1, 2})), N(L({3}), L({4})));
  for (int k : {-40, 40, 62}) {
    SCOPED_TRACE("scale 2^" + std::to_string(k));
    const HandTree t(scaled(design_d(), std::ldexp(1.0f, k)), shape);
    ASSERT_EQ(t.bvh.validate(5, t.boxes()), "");
    EXPECT_TRUE(near_rel(sah_cost(t.bvh, {1, 1}), 75.0 / 28));
    EXPECT_TRUE(near_rel(t.epo({1, 1}), 3.0 / 13));
  }
  // Through the public API: three triangles spanning +-1e19.
  Scene s;
  const float big = 1e19f;
  s.add_triangle({-big, 0, 0}, {-big * 0.5f, big * 0.5f, 0}, {-big, 0, big * 0.5f});
  s.add_triangle({big, 0, 0}, {big * 0.5f, big * 0.5f, 0}, {big, 0, big * 0.5f});
  s.add_triangle({0, big, 0}, {0, big * 0.5f, big * 0.5f}, {big * 0.5f, big, 0});
  for (const std::string name : {"bvh2.sweep", "bvh2.binned"}) {
    const AccelStats st = Accel::build(s.mesh(), {name}).stats();
    EXPECT_TRUE(std::isfinite(st.sah_cost)) << name << ": " << st.sah_cost;
    EXPECT_TRUE(std::isfinite(st.predicted_nodes_per_ray)) << name;
  }
}

// ---- tree_shape ------------------------------------------------------------------------

TEST(TreeShape, KnownTrees) {
  {
    // ((T0, {T1,T2}), {T3,T4}): leaves at depths 3, 3, 2 with 1, 2, 2 triangles.
    const HandTree t(design_d(), N(N(L({0}), L({1, 2})), L({3, 4})));
    const TreeShape s = tree_shape(t.bvh);
    EXPECT_EQ(s.max_depth, 3u);
    EXPECT_EQ(s.max_depth, t.bvh.depth());
    EXPECT_TRUE(near_rel(s.average_leaf_depth, 8.0 / 3));
    EXPECT_EQ(s.leaf_size_histogram, (std::vector<std::size_t>{0, 1, 2}));
  }
  {
    // A chain: (T0, (T1, (T2, {T3, T4}))): leaves at depths 2, 3, 4, 4.
    const HandTree t(design_d(), N(L({0}), N(L({1}), N(L({2}), L({3, 4})))));
    ASSERT_EQ(t.bvh.validate(5, t.boxes()), "");
    const TreeShape s = tree_shape(t.bvh);
    EXPECT_EQ(s.max_depth, 4u);
    EXPECT_TRUE(near_rel(s.average_leaf_depth, 13.0 / 4));
    EXPECT_EQ(s.leaf_size_histogram, (std::vector<std::size_t>{0, 3, 1}));
  }
  {
    const HandTree t(design_d(), L({0, 1, 2, 3, 4}));
    const TreeShape s = tree_shape(t.bvh);
    EXPECT_EQ(s.max_depth, 1u);
    EXPECT_TRUE(near_rel(s.average_leaf_depth, 1.0));
    EXPECT_EQ(s.leaf_size_histogram, (std::vector<std::size_t>{0, 0, 0, 0, 0, 1}));
  }
  const TreeShape empty = tree_shape(Bvh2{});
  EXPECT_EQ(empty.max_depth, 0u);
  EXPECT_TRUE(empty.leaf_size_histogram.empty());
}

// ---- The builders on hand-placed triangles, and Accel::stats() -------------------------

TEST(SahBuilders, PickTheHandComputedSplitOfDesignA) {
  // The candidate root splits of design A and their costs (Cn = Ct = 1):
  //   {T0,T1} | {T2}: 1 + (11*2 + 5*1) / 31 = 1.87    {T0,T2} | {T1}: 1 + (17*2 + 5)/31 = 2.26
  //   {T0} | {T1,T2}: 1 + (3*1 + 31*2) / 31 = 3.10    a leaf of three: 3
  // then {T0,T1}: split 1 + (3 + 5) / 11 = 1.73 beats a leaf of two, 2. The tree is
  // ((T0, T1), T2), SAH 55/31, EPO 0, for both builders and any max_leaf_size >= 1.
  const std::vector<Triangle> tris = design_a();
  std::vector<Aabb> boxes;
  for (const Triangle& t : tris) boxes.push_back(box_of(t));
  for (std::uint32_t leaf : {1u, 8u}) {
    for (int builder = 0; builder < 2; ++builder) {
      SCOPED_TRACE(std::string(builder == 0 ? "sweep" : "binned") + " leaf " + std::to_string(leaf));
      std::vector<PrimRef> refs = make_prim_refs(boxes);
      const Bvh2 bvh =
          builder == 0 ? build_sweep_sah(refs, {1, leaf, {}, 1}, ThreadPool::global())
                       : build_binned_sah(refs, {16, 1, leaf, {}, 1}, ThreadPool::global());
      ASSERT_EQ(bvh.validate(3, boxes), "");
      EXPECT_EQ(bvh.nodes.size(), 5u);
      EXPECT_TRUE(near_rel(sah_cost(bvh, {1, 1}), 55.0 / 31));
      std::vector<Triangle> leaf_tris;
      for (std::uint32_t id : bvh.prim_ids) leaf_tris.push_back(tris[id]);
      EXPECT_EQ(end_point_overlap(bvh, leaf_tris, {1, 1}, ThreadPool::global(), 1), 0.0);
      const TreeShape s = tree_shape(bvh);
      EXPECT_EQ(s.max_depth, 3u);
      EXPECT_TRUE(near_rel(s.average_leaf_depth, 8.0 / 3));
    }
  }
}

// stats() reports the metrics of the tree the registered builder makes, with the build's own
// constants (here unequal, so that swapping them shows).
TEST(AccelStatsQuality, MatchTheMetricsOfTheSameTree) {
  const Scene scene = random_soup(2000, 24, 0.1f);
  const Mesh mesh = scene.mesh();
  const std::vector<Triangle> tris = make_triangles(mesh);
  const SahCosts costs{2.0f, 0.5f};
  for (const std::string name : {"bvh2.sweep", "bvh2.binned"}) {
    SCOPED_TRACE(name);
    BuildOptions o;
    o.structure = name;
    o.threads = 1;
    o.max_leaf_size = 6;
    o.min_leaf_size = 1;
    o.bin_count = 12;
    o.traversal_cost = costs.node;
    o.intersection_cost = costs.triangle;
    const AccelStats s = Accel::build(mesh, o).stats();

    std::vector<PrimRef> refs = make_prim_refs(triangle_boxes(mesh));
    const Bvh2 bvh = name == "bvh2.sweep"
                         ? build_sweep_sah(refs, {1, 6, costs, 1}, ThreadPool::global())
                         : build_binned_sah(refs, {12, 1, 6, costs, 1}, ThreadPool::global());
    std::vector<Triangle> leaf_tris;
    for (std::uint32_t id : bvh.prim_ids) leaf_tris.push_back(tris[id]);
    const TreeShape shape = tree_shape(bvh);
    // Areas in double, as the metrics compute them (a float half area overflows past 1e19).
    auto half_area = [](const Aabb& b) {
      const double x = double(b.hi.x) - b.lo.x, y = double(b.hi.y) - b.lo.y,
                   z = double(b.hi.z) - b.lo.z;
      return x * y + y * z + z * x;
    };
    double all_areas = 0, leaf_areas = 0;
    for (const Bvh2Node& n : bvh.nodes) {
      all_areas += half_area(n.box);
      if (n.is_leaf()) leaf_areas += half_area(n.box) * n.count;
    }
    const double root = half_area(bvh.nodes[0].box);

    EXPECT_EQ(s.traversal_cost, 2.0);
    EXPECT_EQ(s.intersection_cost, 0.5);
    EXPECT_EQ(s.nodes, bvh.nodes.size());
    EXPECT_EQ(s.depth, shape.max_depth);
    EXPECT_TRUE(near_rel(s.sah_cost, sah_cost(bvh, costs), 1e-12));
    EXPECT_TRUE(near_rel(s.epo, end_point_overlap(bvh, leaf_tris, costs, ThreadPool::global(), 1),
                         1e-12));
    EXPECT_GT(s.epo, 0.0);
    EXPECT_TRUE(near_rel(s.predicted_nodes_per_ray, all_areas / root, 1e-9));
    EXPECT_TRUE(near_rel(s.predicted_triangles_per_ray, leaf_areas / root, 1e-9));
    EXPECT_TRUE(near_rel(s.average_leaf_depth, shape.average_leaf_depth, 1e-12));
    EXPECT_EQ(s.leaf_size_histogram, shape.leaf_size_histogram);
    EXPECT_LE(s.leaf_size_histogram.size(), 7u);  // no leaf above max_leaf_size = 6
    // The SAH cost is the two predictions weighted by the constants, once the leaves' share
    // is taken out of the node prediction (a leaf costs Ct * count, not Cn).
    double leaf_only = 0;
    for (const Bvh2Node& n : bvh.nodes)
      if (n.is_leaf()) leaf_only += half_area(n.box);
    EXPECT_TRUE(near_rel(s.sah_cost,
                         costs.node * (s.predicted_nodes_per_ray - leaf_only / root) +
                             costs.triangle * s.predicted_triangles_per_ray,
                         1e-9));
  }
}

TEST(AccelStatsQuality, DoublingBothCostsDoublesSahAndEpoAndKeepsTheTree) {
  // Only the ratio of the constants steers a build, and a factor of 2 is exact in float.
  const Mesh mesh = random_soup(1500, 25, 0.1f).mesh();
  for (const std::string name : {"bvh2.sweep", "bvh2.binned"}) {
    SCOPED_TRACE(name);
    BuildOptions a;
    a.structure = name;
    a.traversal_cost = 1.5f;
    a.intersection_cost = 0.75f;
    BuildOptions b = a;
    b.traversal_cost = 3.0f;
    b.intersection_cost = 1.5f;
    const AccelStats sa = Accel::build(mesh, a).stats(), sb = Accel::build(mesh, b).stats();
    EXPECT_EQ(sa.nodes, sb.nodes);
    EXPECT_TRUE(near_rel(sb.sah_cost, 2 * sa.sah_cost, 1e-12));
    EXPECT_TRUE(near_rel(sb.epo, 2 * sa.epo, 1e-12));
    EXPECT_EQ(sa.predicted_nodes_per_ray, sb.predicted_nodes_per_ray);
    EXPECT_EQ(sa.predicted_triangles_per_ray, sb.predicted_triangles_per_ray);
  }
}

TEST(AccelStatsQuality, NaiveIsOneLeafOfEveryTriangle) {
  const Mesh mesh = random_soup(100, 26).mesh();
  BuildOptions o;
  o.structure = "naive";
  o.intersection_cost = 0.5f;
  const AccelStats s = Accel::build(mesh, o).stats();
  EXPECT_TRUE(near_rel(s.sah_cost, 100 * 0.5));
  EXPECT_TRUE(near_rel(s.predicted_triangles_per_ray, 100.0));
  EXPECT_EQ(s.epo, 0.0);
}

}  // namespace
}  // namespace hitscan::test
