// Accel::update: refitted or rebuilt, every structure answers on the moved vertices as naive
// built on them does; the refit keeps the layouts' invariants; the policy rebuilds a degraded
// tree; bad input and interruption leave the Accel as it was.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "builders/collapse.hpp"
#include "builders/prim_ref.hpp"
#include "expect_hits.hpp"
#include "hitscan/error.hpp"
#include "optimize/refit.hpp"
#include "query/bvh2_structure.hpp"
#include "scenes.hpp"

namespace hitscan::test {
namespace {

/// Every vertex moved by a travelling wave: neighbours move together, the tree stays good.
Scene waved(const Scene& s, float phase, float amplitude = 0.05f) {
  Scene out = s;
  out.name = s.name + " waved";
  for (std::size_t i = 0; i < out.vertex_count(); ++i) {
    float* p = &out.vertices[3 * i];
    const float x = p[0], y = p[1], z = p[2];
    p[0] += amplitude * std::sin(7 * y + phase);
    p[1] += amplitude * std::cos(5 * z + 2 * phase);
    p[2] += amplitude * std::sin(6 * x - phase);
  }
  return out;
}

/// Every triangle flown away from the box's centre by `factor` times its centroid's offset:
/// leaves' triangles part, the refitted tree degrades. Needs unshared vertices (a soup).
Scene exploded(const Scene& s, float factor) {
  Scene out = s;
  out.name = s.name + " exploded";
  Vec3f lo, hi;
  s.bounds(lo, hi);
  const Vec3f centre = (lo + hi) * 0.5f;
  for (std::size_t f = 0; f < s.face_count(); ++f) {
    const Vec3f c = (s.corner(f, 0) + s.corner(f, 1) + s.corner(f, 2)) * (1.0f / 3.0f);
    const Vec3f move = (c - centre) * factor;
    for (int k = 0; k < 3; ++k) {
      float* p = &out.vertices[3 * std::size_t(s.faces[3 * f + k])];
      p[0] += move.x, p[1] += move.y, p[2] += move.z;
    }
  }
  return out;
}

/// Face 0 collapsed to a point (now degenerate), and every degenerate face given area.
Scene degeneracies_swapped(const Scene& s) {
  Scene out = s;
  const Mesh mesh = s.mesh();
  const std::int32_t* f0 = &s.faces[0];
  for (int k = 1; k < 3; ++k)
    for (int a = 0; a < 3; ++a) out.vertices[3 * f0[k] + a] = s.vertices[3 * f0[0] + a];
  for (std::size_t f = 1; f < s.face_count(); ++f)
    if (mesh.is_degenerate(f)) {
      float* p = &out.vertices[3 * std::size_t(s.faces[3 * f + 2])];
      p[0] += 0.01f, p[1] -= 0.02f, p[2] += 0.015f;
    }
  return out;
}

bool refits(const std::string& variant) { return variant.rfind("bvh", 0) == 0; }

class Refit : public ::testing::TestWithParam<std::string> {};

TEST_P(Refit, EveryUpdateAnswersAsNaiveOnTheMovedVertices) {
  const std::string variant = GetParam();
  // A welded mesh that waves, a soup that explodes, degenerate faces that appear and vanish.
  const Scene sphere = closed_sphere(6), soup = random_soup(1500, 5), degen = with_degenerates(400, 2);
  const std::vector<std::pair<Scene, std::vector<Scene>>> cases = {
      {sphere, {waved(sphere, 0.3f), waved(sphere, 1.1f), waved(sphere, 2.0f, 0.3f)}},
      {soup, {exploded(soup, 0.5f), exploded(soup, 3.0f)}},
      {degen, {degeneracies_swapped(degen), degen}},
  };
  for (const auto& [start, frames] : cases) {
    Accel accel = Accel::build(start.mesh(), variant_options(variant));
    for (const Scene& frame : frames) {
      SCOPED_TRACE(frame.name);
      const UpdateReport r = accel.update(frame.mesh(), {Rebuild::never});
      EXPECT_EQ(r.refitted, refits(variant));
      EXPECT_EQ(r.rebuilt, !refits(variant));
      const Rays rays = random_rays(frame, 1500, 17);
      const Mesh mesh = frame.mesh();
      const Accel naive = Accel::build(mesh, {"naive"});
      const Hits expected = intersect(naive, rays.view());
      EXPECT_TRUE(hits_match(mesh, rays.view(), expected, intersect(accel, rays.view())));
      EXPECT_TRUE(occluded_match(rays.view(), expected, occluded(accel, rays.view())));
      if (!traces_batches(variant) && variant.rfind("cuda", 0) != 0) {
        const HitList a = naive.intersect_all(rays.view()), b = accel.intersect_all(rays.view());
        EXPECT_EQ(a.offsets, b.offsets);
        EXPECT_EQ(a.prim, b.prim);
        EXPECT_EQ(a.t, b.t);
      }
    }
    EXPECT_EQ(accel.stats().refits, refits(variant) ? frames.size() : 0u);
  }
}

INSTANTIATE_TEST_SUITE_P(AllStructures, Refit, testing::ValuesIn(structure_variants()),
                         structure_test_name);

TEST(Refit, KeepsTheLayoutsInvariants) {
  const Scene soup = random_soup(800, 9);
  const Scene moved = exploded(waved(soup, 0.7f, 0.2f), 1.5f);
  const Mesh before = soup.mesh(), after = moved.mesh();
  for (const char* name : {"bvh2.binned", "bvh2.sbvh", "bvh2.optimized"}) {
    SCOPED_TRACE(name);
    Bvh2 bvh = build_bvh2(name, before, {}, ThreadPool::global());
    const References refs =
        std::string(name) == "bvh2.sbvh" ? References::duplicated : References::unique;
    BvhN<8> wide = collapse_to_wide<8>(bvh, make_triangles(before), 4);
    BvhN<4> wide4 = collapse_to_wide<4>(bvh, make_triangles(before), 4);
    // Before the refit the moved triangles stick out of the old boxes ...
    EXPECT_NE(bvh.validate(after.triangle_count(), triangle_boxes(after), refs), "");
    refit(bvh, after, ThreadPool::global(), 0);
    refit(wide, after, make_triangles(after), ThreadPool::global(), 0);
    refit(wide4, after, make_triangles(after), ThreadPool::global(), 1);
    // ... after it every box bounds what lies under it.
    EXPECT_EQ(bvh.validate(after.triangle_count(), triangle_boxes(after), refs), "");
    EXPECT_EQ(wide.validate(after.triangle_count(), triangle_boxes(after), refs), "");
    EXPECT_EQ(wide4.validate(after.triangle_count(), triangle_boxes(after), refs), "");
    // And refitted back, the binary tree's boxes are the built ones (an SBVH's leaves then
    // bound whole triangles, not their clipped parts).
    const Bvh2 built = build_bvh2(name, before, {}, ThreadPool::global());
    refit(bvh, before, ThreadPool::global(), 0);
    if (refs == References::unique) {
      ASSERT_EQ(bvh.nodes.size(), built.nodes.size());
      for (std::size_t i = 0; i < bvh.nodes.size(); ++i)
        for (int a = 0; a < 3; ++a) {
          ASSERT_EQ(bvh.nodes[i].box.lo[a], built.nodes[i].box.lo[a]) << "node " << i;
          ASSERT_EQ(bvh.nodes[i].box.hi[a], built.nodes[i].box.hi[a]) << "node " << i;
        }
    }
  }
}

TEST(Update, RebuildPolicies) {
  const Scene soup = random_soup(3000, 3);
  const Scene small = waved(soup, 0.2f, 0.002f), big = exploded(soup, 4.0f);
  {
    Accel accel = Accel::build(soup.mesh());
    const double built = accel.stats().sah_cost;
    const UpdateReport r = accel.update(small.mesh());  // automatic: barely degraded
    EXPECT_TRUE(r.refitted);
    EXPECT_FALSE(r.rebuilt);
    EXPECT_EQ(r.build_sah_cost, built);
    EXPECT_LT(r.sah_growth, 1.5);
    const UpdateReport e = accel.update(big.mesh());  // automatic: refit, degraded, rebuilt
    EXPECT_TRUE(e.refitted);
    EXPECT_TRUE(e.rebuilt);
    EXPECT_GT(e.refit_sah_growth, 1.5);
    EXPECT_EQ(e.sah_cost, e.build_sah_cost);
    EXPECT_EQ(e.sah_growth, 1.0);
    EXPECT_LT(e.sah_cost, e.refit_sah_cost);
    EXPECT_EQ(accel.stats().refits, 0u);
    EXPECT_EQ(accel.stats().build_sah_cost, e.sah_cost);
  }
  {
    Accel accel = Accel::build(soup.mesh());
    const double built = accel.stats().sah_cost;
    const UpdateReport r = accel.update(big.mesh(), {Rebuild::never});
    EXPECT_TRUE(r.refitted);
    EXPECT_FALSE(r.rebuilt);
    EXPECT_GT(r.sah_growth, 1.5);
    EXPECT_EQ(accel.stats().sah_growth, r.sah_growth);
    EXPECT_EQ(accel.stats().sah_cost, r.sah_cost);
    EXPECT_EQ(accel.stats().build_sah_cost, built);
    EXPECT_EQ(accel.stats().refits, 1u);
    const UpdateReport a = accel.update(big.mesh(), {Rebuild::always});
    EXPECT_FALSE(a.refitted);
    EXPECT_TRUE(a.rebuilt);
    EXPECT_EQ(accel.stats().refits, 0u);
    EXPECT_LT(a.sah_cost, r.sah_cost);
  }
}

TEST(Update, GrowthIsPerUnitOfSurface) {
  // Moved and scaled as a whole, the tree is as good as built; the cost relative to the box
  // stays too. Flown apart, the cost relative to the box falls while the growth rises.
  const Scene soup = random_soup(2000, 4);
  Scene moved = soup;
  for (float& x : moved.vertices) x = 2.0f * x + 3.0f;
  Accel accel = Accel::build(soup.mesh(), {"bvh2.binned"});
  const UpdateReport r = accel.update(moved.mesh(), {Rebuild::never});
  EXPECT_NEAR(r.sah_growth, 1.0, 1e-4);
  EXPECT_NEAR(r.sah_cost, r.build_sah_cost, 1e-4 * r.build_sah_cost);
  const UpdateReport e = accel.update(exploded(moved, 3.0f).mesh(), {Rebuild::never});
  EXPECT_LT(e.sah_cost, r.sah_cost);
  EXPECT_GT(e.sah_growth, 2.0);
}

TEST(Update, BadInputAndInterruptionLeaveTheAccelAsItWas) {
  const Scene soup = random_soup(500, 8);
  Accel accel = Accel::build(soup.mesh());
  const Rays rays = random_rays(soup, 500, 3);
  const Hits before = intersect(accel, rays.view());
  const auto expect_unchanged = [&] {
    EXPECT_TRUE(identical(before, intersect(accel, rays.view())));
    EXPECT_EQ(accel.stats().refits, 0u);
  };
  Scene fewer = soup;  // one vertex and face less
  fewer.vertices.resize(fewer.vertices.size() - 9), fewer.faces.resize(fewer.faces.size() - 3);
  EXPECT_THROW(accel.update(fewer.mesh()), Error);
  Scene reordered = soup;
  std::swap(reordered.faces[0], reordered.faces[1]);
  try {
    accel.update(reordered.mesh());
    ADD_FAILURE() << "other faces accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::invalid_shape);
    EXPECT_NE(std::string(e.what()).find("faces[0]"), std::string::npos) << e.what();
  }
  UpdateOptions lax;
  lax.max_sah_growth = 0.5;
  EXPECT_THROW(accel.update(exploded(soup, 1).mesh(), lax), Error);
  expect_unchanged();
  Interrupt stop;
  stop.stop = true;
  UpdateOptions always{Rebuild::always};
  always.interrupt = &stop;
  try {
    accel.update(exploded(soup, 2).mesh(), always);
    ADD_FAILURE() << "an interrupted rebuild returned";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::interrupted);
  }
  expect_unchanged();
  EXPECT_EQ(accel.mesh().vertices()[0].x, soup.vertices[0]);
}

TEST(Update, PointQueriesFollowTheVertices) {
  const Scene sphere = closed_sphere(6);
  Scene moved = sphere;
  for (std::size_t i = 0; i < moved.vertex_count(); ++i) moved.vertices[3 * i] += 10;
  Accel accel = Accel::build(sphere.mesh());
  const float origin[3] = {0, 0, 0};
  float d0 = 0, d1 = 0;
  accel.closest_points(origin, 1, INFINITY, {nullptr, nullptr, nullptr, nullptr, &d0});
  accel.update(moved.mesh());
  accel.closest_points(origin, 1, INFINITY, {nullptr, nullptr, nullptr, nullptr, &d1});
  EXPECT_NEAR(d0, 1.0f, 0.1f);
  EXPECT_NEAR(d1, 9.0f, 0.1f);
}

}  // namespace
}  // namespace hitscan::test
