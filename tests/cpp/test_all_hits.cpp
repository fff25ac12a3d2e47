// intersect_all() and count_hits(): every structure that answers them against a brute-force
// loop over all triangles (each hit in (tmin, tmax), sorted by t then prim), the nearest
// max_hits a prefix of all hits, the first hit the closest hit, and on closed meshes the
// crossings of rays through shared edges and vertices counted once (odd from inside, even
// from outside).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <tuple>
#include <vector>

#include "expect_hits.hpp"
#include "geometry/triangle.hpp"
#include "hitscan/accel.hpp"
#include "hitscan/error.hpp"
#include "scenes.hpp"

namespace hitscan::test {
namespace {

const std::vector<Case>& cases() {
  static const std::vector<Case> c = generator_cases();
  return c;
}

/// Every triangle the ray hits in its interval, by the scalar watertight test, sorted.
HitList brute_force(const Scene& scene, const RayBatchView& rays) {
  HitList list;
  list.offsets.push_back(0);
  const Mesh mesh = scene.mesh();
  const std::vector<Triangle> tris = make_triangles(mesh);
  for (std::size_t i = 0; i < rays.count; ++i) {
    const WatertightRay wr = WatertightRay::make(rays.origin(i), rays.direction(i));
    std::vector<std::tuple<float, std::int32_t, float, float>> found;
    for (std::size_t k = 0; k < tris.size(); ++k) {
      TriangleHit h;
      if (intersect_triangle(wr, tris[k], rays.t_min(i), rays.t_max(i), h))
        found.emplace_back(h.t, std::int32_t(k), h.u, h.v);
    }
    std::sort(found.begin(), found.end());
    for (const auto& [t, prim, u, v] : found) {
      list.t.push_back(t), list.prim.push_back(prim), list.u.push_back(u), list.v.push_back(v);
    }
    list.offsets.push_back(list.t.size());
  }
  return list;
}

::testing::AssertionResult same_lists(const HitList& expected, const HitList& got) {
  if (got.offsets.size() != expected.offsets.size())
    return ::testing::AssertionFailure() << "offsets has " << got.offsets.size()
                                         << " entries; expected " << expected.offsets.size();
  for (std::size_t i = 0; i + 1 < expected.offsets.size(); ++i) {
    const std::uint64_t a = expected.offsets[i], b = expected.offsets[i + 1];
    if (got.offsets[i] != a || got.offsets[i + 1] != b)
      return ::testing::AssertionFailure()
             << "ray " << i << ": " << got.offsets[i + 1] - got.offsets[i] << " hits; expected "
             << b - a;
    for (std::uint64_t k = a; k < b; ++k)
      if (got.prim[k] != expected.prim[k] || got.t[k] != expected.t[k] ||
          got.u[k] != expected.u[k] || got.v[k] != expected.v[k])
        return ::testing::AssertionFailure()
               << "ray " << i << ", hit " << k - a << ": prim " << got.prim[k] << " t "
               << got.t[k] << "; expected prim " << expected.prim[k] << " t " << expected.t[k];
  }
  return ::testing::AssertionSuccess();
}

/// The first max_hits hits of each ray of a list.
HitList nearest(const HitList& all, std::size_t max_hits) {
  HitList list;
  list.offsets.push_back(0);
  for (std::size_t i = 0; i + 1 < all.offsets.size(); ++i) {
    const std::uint64_t a = all.offsets[i];
    const std::uint64_t b = std::min<std::uint64_t>(all.offsets[i + 1], a + max_hits);
    for (std::uint64_t k = a; k < b; ++k) {
      list.t.push_back(all.t[k]), list.prim.push_back(all.prim[k]);
      list.u.push_back(all.u[k]), list.v.push_back(all.v[k]);
    }
    list.offsets.push_back(list.t.size());
  }
  return list;
}

std::vector<std::string> all_hit_variants() {
  std::vector<std::string> out;
  for (const std::string& v : structure_variants())
    if (v.rfind("dacrt", 0) != 0 && v.rfind("cuda", 0) != 0) out.push_back(v);
  return out;
}

/// brute_force() of every case, computed once per test process.
const std::vector<HitList>& brute_force_lists() {
  static const std::vector<HitList> lists = [] {
    std::vector<HitList> out;
    for (const Case& c : cases()) out.push_back(brute_force(c.scene, c.rays.view()));
    return out;
  }();
  return lists;
}

class AllHitsOf : public testing::TestWithParam<std::string> {};

TEST_P(AllHitsOf, MatchesBruteForceWithoutDedup) {
  for (std::size_t n = 0; n < cases().size(); ++n) {
    const Case& c = cases()[n];
    SCOPED_TRACE(c.scene.name);
    const Accel accel = Accel::build(c.scene.mesh(), variant_options(GetParam()));
    const HitList& expected = brute_force_lists()[n];
    EXPECT_TRUE(same_lists(expected, accel.intersect_all(c.rays.view(), {0, Dedup::none})));
    for (std::size_t k : {1u, 2u, 5u}) {
      SCOPED_TRACE("max_hits " + std::to_string(k));
      EXPECT_TRUE(same_lists(nearest(expected, k),
                             accel.intersect_all(c.rays.view(), {k, Dedup::none})));
    }
  }
}

TEST_P(AllHitsOf, SharedDedupMatchesNaiveAndCounts) {
  for (const Case& c : cases()) {
    SCOPED_TRACE(c.scene.name);
    const Mesh mesh = c.scene.mesh();
    const Accel naive = Accel::build(mesh, {"naive"});
    const Accel accel = Accel::build(mesh, variant_options(GetParam(), 0, 13));
    const HitList expected = naive.intersect_all(c.rays.view());
    const HitList got = accel.intersect_all(c.rays.view());
    EXPECT_TRUE(same_lists(expected, got));
    for (std::size_t k : {1u, 3u})
      EXPECT_TRUE(same_lists(nearest(expected, k), accel.intersect_all(c.rays.view(), {k})));
    std::vector<std::uint32_t> counts(c.rays.size(), 12345);
    accel.count_hits(c.rays.view(), counts.data());
    for (std::size_t i = 0; i < counts.size(); ++i)
      ASSERT_EQ(counts[i], got.offsets[i + 1] - got.offsets[i]) << "ray " << i;
    // One thread gives the same lists as all of them.
    EXPECT_TRUE(same_lists(got, accel.intersect_all(c.rays.view(), {}, {1, nullptr})));
  }
}

INSTANTIATE_TEST_SUITE_P(AllStructures, AllHitsOf, testing::ValuesIn(all_hit_variants()),
                         structure_test_name);

TEST(AllHits, FirstHitIsTheClosestHit) {
  for (const Case& c : cases()) {
    SCOPED_TRACE(c.scene.name);
    const Accel naive = Accel::build(c.scene.mesh(), {"naive"});
    const Hits closest = intersect(naive, c.rays.view());
    for (Dedup dedup : {Dedup::none, Dedup::shared}) {
      const HitList all = naive.intersect_all(c.rays.view(), {0, dedup});
      for (std::size_t i = 0; i < closest.size(); ++i) {
        const bool any = all.offsets[i + 1] > all.offsets[i];
        ASSERT_EQ(any, closest.found(i)) << "ray " << i;
        if (!any) continue;
        const std::uint64_t k = all.offsets[i];
        ASSERT_EQ(all.t[k], closest.t[i]) << "ray " << i;
        ASSERT_EQ(all.prim[k], closest.prim[i]) << "ray " << i;  // naive: lowest id of a tie
      }
    }
  }
}

// Rays through every edge midpoint and vertex of closed meshes: a crossing of a shared edge
// or vertex counts once, so the count is odd from inside and even from outside; on the convex
// cube exactly 1 and 2. Without dedup the same rays report more (several triangles there).
TEST(AllHits, SharedCrossingsCountOnceOnClosedMeshes) {
  for (const Scene& scene : {closed_cube(3), closed_sphere(4)}) {
    SCOPED_TRACE(scene.name);
    const bool cube = scene.name.find("cube") != std::string::npos;
    const Rays rays = closed_mesh_feature_rays(scene);
    for (const char* structure : {"naive", "bvh8", "kdtree.sah", "octree"}) {
      SCOPED_TRACE(structure);
      const Accel accel = Accel::build(scene.mesh(), {structure});
      std::vector<std::uint32_t> shared(rays.size()), all(rays.size());
      accel.count_hits(rays.view(), shared.data(), Dedup::shared);
      accel.count_hits(rays.view(), all.data(), Dedup::none);
      std::size_t checked = 0, more_without = 0;
      for (std::size_t i = 0; i < rays.size(); ++i) {
        const float r = max_abs(rays.origin(i));
        if (!cube && r > 0.5f && r < 1.5f) continue;  // not surely inside or outside
        const bool inside = cube ? r < 1.0f : r <= 0.5f;
        ++checked;
        more_without += all[i] > shared[i];
        ASSERT_GE(all[i], shared[i]) << "ray " << i;
        if (cube) ASSERT_EQ(shared[i], inside ? 1u : 2u) << "ray " << i;
        else ASSERT_EQ(shared[i] % 2, inside ? 1u : 0u) << "ray " << i << ": " << shared[i];
      }
      EXPECT_GT(checked, rays.size() / 2);
      EXPECT_GT(more_without, checked / 4);  // the dedup had crossings to merge
    }
  }
}

TEST(AllHits, UnsupportedStructuresAndBadRaysAreErrors) {
  const Scene scene = random_soup(50, 7);
  Rays rays = random_rays(scene, 10, 8);
  const Accel dacrt = Accel::build(scene.mesh(), {"dacrt"});
  try {
    (void)dacrt.intersect_all(rays.view());
    FAIL() << "dacrt answered intersect_all()";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::unsupported);
    EXPECT_NE(std::string(e.what()).find("dacrt"), std::string::npos) << e.what();
  }
  rays.directions[3] = std::nanf("");
  const Accel bvh = Accel::build(scene.mesh(), {"bvh8"});
  std::vector<std::uint32_t> counts(rays.size(), 7);
  EXPECT_THROW((void)bvh.intersect_all(rays.view()), Error);
  EXPECT_THROW(bvh.count_hits(rays.view(), counts.data()), Error);
  for (std::uint32_t c : counts) EXPECT_EQ(c, 7u);  // nothing written
}

TEST(AllHits, EmptyBatch) {
  const Accel accel = Accel::build(random_soup(20, 3).mesh(), {"bvh8"});
  const HitList list = accel.intersect_all(Rays{}.view());
  ASSERT_EQ(list.offsets.size(), 1u);
  EXPECT_EQ(list.offsets[0], 0u);
  EXPECT_TRUE(list.t.empty());
}

}  // namespace
}  // namespace hitscan::test

namespace hitscan::test {
namespace {

// A ray starting exactly on a triangle's plane (z = 0, exact in float) hits it at t = 0: only
// with include_tmin, in every structure, for closest, any and all hits.
TEST(IncludeTmin, CountsAHitAtTheStart) {
  Scene scene;
  scene.name = "floor";
  scene.add_triangle({-1, -1, 0}, {1, -1, 0}, {0, 1, 0});
  scene.add_triangle({-1, -1, 2}, {1, -1, 2}, {0, 1, 2});
  Rays rays;
  for (int i = 0; i < 40; ++i) rays.add({0.01f * float(i % 7), -0.02f * float(i % 5), 0}, {0, 0, 1});
  for (const std::string& variant : structure_variants()) {
    SCOPED_TRACE(variant);
    const Accel accel = Accel::build(scene.mesh(), variant_options(variant));
    RayBatchView view = rays.view();
    const Hits open = intersect(accel, view);
    view.include_tmin = true;
    const Hits closed = intersect(accel, view);
    const std::vector<std::uint8_t> blocked = occluded(accel, view);
    for (std::size_t i = 0; i < rays.size(); ++i) {
      ASSERT_EQ(open.prim[i], 1) << "ray " << i;
      ASSERT_EQ(open.t[i], 2.0f);
      ASSERT_EQ(closed.prim[i], 0) << "ray " << i;
      ASSERT_EQ(closed.t[i], 0.0f);
      ASSERT_EQ(blocked[i], 1);
    }
    if (variant.rfind("dacrt", 0) == 0 || variant.rfind("cuda", 0) == 0) continue;
    const HitList all = accel.intersect_all(view);
    for (std::size_t i = 0; i < rays.size(); ++i) ASSERT_EQ(all.offsets[i + 1] - all.offsets[i], 2u);
  }
}

}  // namespace
}  // namespace hitscan::test

namespace hitscan::test {
namespace {

// Rays leaving a point of a triangle, with that triangle excluded: naive's closest hit is the
// loop's over every other triangle, and every structure agrees with naive for closest, any and
// all hits. Without the exclusion many would report their own triangle near t = 0.
TEST(ExcludePrim, SkipsTheTriangleARayLeaves) {
  for (const Scene& scene : {random_soup(300, 21), closed_sphere(6), coplanar(100, 22)}) {
    SCOPED_TRACE(scene.name);
    const Mesh mesh = scene.mesh();
    const std::vector<Triangle> tris = make_triangles(mesh);
    Rng rng(23);
    Rays rays;
    std::vector<std::int32_t> exclude;
    for (std::size_t k = 0; k < 1500; ++k) {
      const std::size_t f = k < 800 ? k / 16 % scene.face_count() : k % scene.face_count();
      const float a = rng.uniform(), b = rng.uniform() * (1 - a);
      const Vec3f p0 = scene.corner(f, 0), p1 = scene.corner(f, 1), p2 = scene.corner(f, 2);
      const Vec3f o{p0.x + a * (p1.x - p0.x) + b * (p2.x - p0.x),
                    p0.y + a * (p1.y - p0.y) + b * (p2.y - p0.y),
                    p0.z + a * (p1.z - p0.z) + b * (p2.z - p0.z)};
      // Groups of 16 from one triangle towards one point, as shadow rays towards a light:
      // coherent, so the wide BVHs trace them as packets; the rest in random directions.
      const bool packet = k < 800;
      const Vec3f light{2.5f, 3.0f, 2.0f};
      rays.add(o, packet ? Vec3f{light.x - o.x, light.y - o.y, light.z - o.z} : rng.unit_vector());
      const std::size_t source = packet ? k / 16 % scene.face_count() : f;
      exclude.push_back(k % 5 == 4 ? invalid_prim : std::int32_t(source));  // some exclude none
    }
    RayBatchView view = rays.view();
    view.exclude_prim = exclude.data();
    const Accel naive = Accel::build(mesh, {"naive"});
    const Hits expected = intersect(naive, view);
    std::size_t own_hits = 0;
    for (std::size_t i = 0; i < rays.size(); ++i) {
      const WatertightRay wr = WatertightRay::make(rays.origin(i), rays.direction(i));
      float best = inf;
      std::int32_t prim = invalid_prim;
      for (std::size_t k = 0; k < tris.size(); ++k) {
        TriangleHit h;
        if (std::int32_t(k) == exclude[i] || !intersect_triangle(wr, tris[k], 0.0f, inf, h)) continue;
        if (h.t < best) best = h.t, prim = std::int32_t(k);
      }
      ASSERT_EQ(expected.prim[i], prim) << "ray " << i;
      ASSERT_EQ(expected.t[i], best) << "ray " << i;
      TriangleHit h;
      own_hits += exclude[i] != invalid_prim &&
                  intersect_triangle(wr, tris[std::size_t(exclude[i])], 0.0f, inf, h);
    }
    if (scene.name != "closed_sphere") {
      EXPECT_GT(own_hits, 0u);  // the exclusion had work to do
    }
    for (const std::string& variant : structure_variants()) {
      SCOPED_TRACE(variant);
      const Accel accel = Accel::build(mesh, variant_options(variant));
      EXPECT_TRUE(hits_match(mesh, view, expected, intersect(accel, view)));
      EXPECT_TRUE(occluded_match(view, expected, occluded(accel, view)));
      if (variant.rfind("dacrt", 0) == 0 || variant.rfind("cuda", 0) == 0) continue;
      const HitList all = accel.intersect_all(view, {0, Dedup::none});
      for (std::size_t i = 0; i < rays.size(); ++i)
        for (std::uint64_t k = all.offsets[i]; k < all.offsets[i + 1]; ++k)
          ASSERT_NE(all.prim[k], exclude[i]) << "ray " << i;
    }
  }
  const Accel accel = Accel::build(random_soup(10, 1).mesh(), {"bvh8"});
  Rays rays = random_rays(random_soup(10, 1), 3, 2);
  const std::int32_t bad[3] = {0, 10, -1};
  RayBatchView view = rays.view();
  view.exclude_prim = bad;
  EXPECT_THROW(intersect(accel, view), Error);
}

}  // namespace
}  // namespace hitscan::test
