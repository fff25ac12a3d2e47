// Every registered structure against the naive reference: closest hit (tie-aware), any hit,
// visibility, on every generator and on the shared scenes, with tmin/tmax as scalars and as
// per-ray arrays, for several leaf sizes; results independent of thread counts and of
// concurrent callers; empty batches.
#include <gtest/gtest.h>

#include <string>
#include <thread>
#include <vector>

#include "expect_hits.hpp"
#include "hitscan/accel.hpp"
#include "scenes.hpp"

namespace hitscan::test {
namespace {

class Structures : public testing::TestWithParam<std::string> {
 protected:
  Accel build(const Mesh& mesh, std::uint32_t leaf = 4, unsigned threads = 0) const {
    return Accel::build(mesh, variant_options(GetParam(), threads, leaf));
  }
};

// Cases are built once per test process (each ctest entry is its own process).
const std::vector<Case>& cases() {
  static const std::vector<Case> c = generator_cases();
  return c;
}

TEST(Registry, ListsNaiveFirstAndNamesAreUnique) {
  const auto names = structures();
  ASSERT_FALSE(names.empty());
  EXPECT_EQ(names.front(), "naive");
  for (std::size_t i = 0; i < names.size(); ++i)
    for (std::size_t j = i + 1; j < names.size(); ++j) EXPECT_NE(names[i], names[j]);
}

TEST_P(Structures, IntersectMatchesNaiveWithPerRayIntervals) {
  for (const Case& c : cases()) {
    SCOPED_TRACE(c.scene.name);
    const Mesh mesh = c.scene.mesh();
    const Accel naive = Accel::build(mesh, {"naive"});
    const Hits expected = intersect(naive, c.rays.view());
    for (std::uint32_t leaf : {1u, 4u, 13u}) {
      SCOPED_TRACE("max_leaf_size " + std::to_string(leaf));
      const Accel accel = build(mesh, leaf);
      EXPECT_TRUE(hits_match(mesh, c.rays.view(), expected, intersect(accel, c.rays.view())));
    }
  }
}

TEST_P(Structures, IntersectMatchesNaiveWithScalarIntervals) {
  const std::pair<float, float> intervals[] = {{0.0f, inf}, {0.0f, 0.7f}, {0.3f, inf},
                                               {0.25f, 1.5f}, {1.0f, 1.0f}, {2.0f, 1.0f}};
  for (const Case& c : cases()) {
    SCOPED_TRACE(c.scene.name);
    const Mesh mesh = c.scene.mesh();
    const Accel naive = Accel::build(mesh, {"naive"});
    const Accel accel = build(mesh);
    for (const auto& [t0, t1] : intervals) {
      SCOPED_TRACE("t in (" + std::to_string(t0) + ", " + std::to_string(t1) + ")");
      const RayBatchView rays = c.rays.view(t0, t1);
      const Hits expected = intersect(naive, rays);
      EXPECT_TRUE(hits_match(mesh, rays, expected, intersect(accel, rays)));
      EXPECT_TRUE(occluded_match(rays, expected, occluded(accel, rays)));
    }
  }
}

TEST_P(Structures, OccludedEqualsNaiveClosestHitFound) {
  for (const Case& c : cases()) {
    SCOPED_TRACE(c.scene.name);
    const Mesh mesh = c.scene.mesh();
    const Hits expected = intersect(Accel::build(mesh, {"naive"}), c.rays.view());
    for (std::uint32_t leaf : {1u, 4u}) {
      SCOPED_TRACE("max_leaf_size " + std::to_string(leaf));
      const Accel accel = build(mesh, leaf);
      EXPECT_TRUE(occluded_match(c.rays.view(), expected, occluded(accel, c.rays.view())));
    }
  }
}

// visible(p, q, eps) is "not occluded on the open segment p + t (q - p), eps < t < 1 - eps".
TEST_P(Structures, VisibleAgreesWithOccludedSemantics) {
  for (const Case& c : cases()) {
    SCOPED_TRACE(c.scene.name);
    const Mesh mesh = c.scene.mesh();
    const Accel naive = Accel::build(mesh, {"naive"});
    const Accel accel = build(mesh);
    // Segments between random points and points on triangles, plus coincident pairs.
    Rng rng(77);
    Vec3f lo, hi;
    c.scene.bounds(lo, hi);
    const Rays from_tris = rays_from_triangles(c.scene, 300, 78);
    std::vector<float> p, q;
    for (std::size_t i = 0; i < from_tris.size(); ++i) {
      const Vec3f a = rng.in_box(lo - Vec3f{0.2f, 0.2f, 0.2f}, hi + Vec3f{0.2f, 0.2f, 0.2f});
      const Vec3f b = i % 10 == 0 ? a : from_tris.origin(i);
      p.insert(p.end(), {a.x, a.y, a.z});
      q.insert(q.end(), {b.x, b.y, b.z});
    }
    const std::size_t n = p.size() / 3;
    for (float eps : {0.0f, 1e-4f, 0.1f}) {
      SCOPED_TRACE("eps " + std::to_string(eps));
      std::vector<std::uint8_t> vis(n, 7);
      accel.visible(p.data(), q.data(), n, eps, vis.data());
      Rays segments;
      for (std::size_t i = 0; i < n; ++i) {
        const Vec3f a{p[3 * i], p[3 * i + 1], p[3 * i + 2]}, b{q[3 * i], q[3 * i + 1], q[3 * i + 2]};
        const Vec3f d = b - a;
        if (d.x == 0 && d.y == 0 && d.z == 0) segments.add(a, {1, 0, 0}, eps, 0.0f);  // empty
        else segments.add(a, d, eps, 1.0f - eps);
      }
      const Hits expected = intersect(naive, segments.view());
      std::size_t bad = 0;
      for (std::size_t i = 0; i < n; ++i) {
        const std::uint8_t want = expected.found(i) ? 0 : 1;
        if (i % 10 == 0) {
          EXPECT_EQ(vis[i], 1) << "coincident pair " << i << " must be visible";
        }
        if (vis[i] != want && ++bad <= 5)
          ADD_FAILURE() << describe_ray(segments.view(), i) << ": visible " << int(vis[i])
                        << ", naive prim " << expected.prim[i];
      }
      EXPECT_EQ(bad, 0u);
    }
  }
}

TEST_P(Structures, QueryThreadCountDoesNotChangeResults) {
  for (const Case& c : cases()) {
    SCOPED_TRACE(c.scene.name);
    const Accel accel = build(c.scene.mesh());
    const Hits one = intersect(accel, c.rays.view(), {1});
    EXPECT_TRUE(identical(one, intersect(accel, c.rays.view(), {0})));
    EXPECT_TRUE(identical(one, intersect(accel, c.rays.view(), {2})));
    EXPECT_EQ(occluded(accel, c.rays.view(), {1}), occluded(accel, c.rays.view(), {0}));
  }
}

TEST_P(Structures, BuildThreadCountDoesNotChangeResults) {
  // Large enough for a parallel build where the structure has one.
  const Scene scene = random_soup(20000, 31, 0.05f);
  const Rays rays = random_rays(scene, 1000, 32);
  const Mesh mesh = scene.mesh();
  const Hits one = intersect(build(mesh, 4, 1), rays.view());
  EXPECT_TRUE(identical(one, intersect(build(mesh, 4, 0), rays.view())));
  EXPECT_TRUE(identical(one, intersect(build(mesh, 4, 2), rays.view())));
}

TEST_P(Structures, ConcurrentQueriesOnOneAccel) {
  const Case& c = cases().front();
  const Accel accel = build(c.scene.mesh());
  const Hits expected = intersect(accel, c.rays.view(), {1});
  const auto expected_occ = occluded(accel, c.rays.view(), {1});
  constexpr int callers = 4;
  std::vector<Hits> got(callers);
  std::vector<std::vector<std::uint8_t>> got_occ(callers);
  std::vector<std::thread> threads;
  for (int k = 0; k < callers; ++k) {
    threads.emplace_back([&, k] {
      for (int rep = 0; rep < 3; ++rep) {
        // Mixed thread counts: some callers use the pool, some stay on their own thread.
        got[std::size_t(k)] = intersect(accel, c.rays.view(), {unsigned(k % 2 == 0 ? 0 : 1)});
        got_occ[std::size_t(k)] = occluded(accel, c.rays.view(), {0});
      }
    });
  }
  for (auto& t : threads) t.join();
  for (int k = 0; k < callers; ++k) {
    EXPECT_TRUE(identical(expected, got[std::size_t(k)])) << "caller " << k;
    EXPECT_EQ(expected_occ, got_occ[std::size_t(k)]) << "caller " << k;
  }
}

TEST_P(Structures, EmptyBatch) {
  const Accel accel = build(cases().front().scene.mesh());
  const RayBatchView none{};  // count 0, all pointers null
  EXPECT_NO_THROW(accel.intersect(none, HitBatchView{}));
  EXPECT_NO_THROW(accel.occluded(none, nullptr));
  EXPECT_NO_THROW(accel.visible(nullptr, nullptr, 0, 0.0f, nullptr));
  // Non-null arrays but count 0: nothing written.
  const Rays rays = random_rays(cases().front().scene, 4, 1);
  RayBatchView view = rays.view();
  view.count = 0;
  Hits h(4);
  accel.intersect(view, h.view());
  EXPECT_EQ(h.prim, std::vector<std::int32_t>(4, -2));
}

TEST_P(Structures, StatsNameTheStructure) {
  const Case& c = cases().front();
  const Accel accel = build(c.scene.mesh());
  const AccelStats s = accel.stats();
  EXPECT_EQ(s.structure, variant_options(GetParam()).structure);
  if (variant_options(GetParam()).kernel != "auto") {
    EXPECT_EQ(s.kernel, variant_options(GetParam()).kernel);
  }
  EXPECT_EQ(s.triangles, c.scene.face_count());
  EXPECT_GT(s.memory_bytes, 0u);
  EXPECT_EQ(accel.mesh().triangle_count(), c.scene.face_count());
}

// The shared benchmark scenes (real meshes with shared edges, zero-area triangles, huge
// coordinate ranges); skipped when ../shared/scenes is absent. One test per scene computes
// naive's answers once and checks every variant against them: naive on 262k triangles is the
// costly part. Unoptimised and sanitizer builds, where naive and the builds run some 20x
// slower, use fewer rays and check one variant per builder and per kernel (sanitizers find
// memory errors by the code paths taken; the release run checks every variant).
std::vector<std::string> shared_scene_variants() {
  std::vector<std::string> out;
  for (const std::string& v : structure_variants()) {
    if (v == "naive") continue;  // the reference itself
    const bool same_builder_other_width = v.rfind("bvh4", 0) == 0 && v != "bvh4";
    const bool collapsed_from_other = v.find('+') != std::string::npos && v != "bvh8+bvh2.sbvh";
    if (slow_build && (same_builder_other_width || collapsed_from_other)) continue;
    out.push_back(v);
  }
  return out;
}

void check_shared_scene(const std::string& file, std::size_t rays_n) {
  const auto path = shared_scene_path(file);
  if (!path) GTEST_SKIP() << file << " not present in " << HITSCAN_SHARED_SCENES_DIR;
  rays_n = slow_build ? rays_n / 10 : rays_n;
  const Scene scene = load_ply(*path);
  const Mesh mesh = scene.mesh();
  const Rays rays = scene_rays(scene, rays_n, 2024);
  const Accel naive = Accel::build(mesh, {"naive"});
  const Hits expected = intersect(naive, rays.view());
  std::size_t found = 0;
  for (std::size_t i = 0; i < expected.size(); ++i) found += expected.found(i);
  EXPECT_GT(found, rays.size() / 10) << "the ray set should mostly hit the scene";
  const float t0 = 0.0f, t1 = 0.5f * (mesh.bounds_max().x - mesh.bounds_min().x);
  const RayBatchView scalar = rays.view(t0, t1);
  const Hits expected_scalar = intersect(naive, scalar);
  for (const std::string& variant : shared_scene_variants()) {
    SCOPED_TRACE(variant);
    const Accel accel = Accel::build(mesh, variant_options(variant, 0, 4));
    EXPECT_TRUE(hits_match(mesh, rays.view(), expected, intersect(accel, rays.view())));
    EXPECT_TRUE(occluded_match(rays.view(), expected, occluded(accel, rays.view())));
    EXPECT_TRUE(hits_match(mesh, scalar, expected_scalar, intersect(accel, scalar)));
  }
}

TEST(SharedScenes, EveryStructureMatchesNaiveOnBunny) { check_shared_scene("bunny.ply", 3000); }
TEST(SharedScenes, EveryStructureMatchesNaiveOnSibenik) {
  check_shared_scene("sibenik.ply", 3000);
}
// Not in unoptimised or sanitizer builds: there its builds alone took minutes, and bunny and
// Sibenik take the same code paths.
#ifndef HITSCAN_TEST_SLOW_BUILD
TEST(SharedScenes, EveryStructureMatchesNaiveOnCrytekSponza) {
  check_shared_scene("crytek_sponza.ply", 1500);
}
#endif

TEST(SharedScenes, LoaderReadsTheManifestCounts) {
  const auto bunny = shared_scene_path("bunny.ply");
  if (!bunny) GTEST_SKIP() << "shared scenes not present at " << HITSCAN_SHARED_SCENES_DIR;
  const Scene s = load_ply(*bunny);
  EXPECT_EQ(s.vertex_count(), 35947u);
  EXPECT_EQ(s.face_count(), 69451u);
  Vec3f lo, hi;
  s.bounds(lo, hi);
  EXPECT_NEAR(lo.x, -0.094690f, 1e-6f);
  EXPECT_NEAR(hi.y, 0.187321f, 1e-6f);
  EXPECT_EQ(s.mesh().degenerate_count(), 0u);
  if (const auto sib = shared_scene_path("sibenik.ply")) {
    const Scene t = load_ply(*sib);
    EXPECT_EQ(t.face_count(), 73564u);
    EXPECT_EQ(t.mesh().degenerate_count(), 8u);
  }
}

INSTANTIATE_TEST_SUITE_P(AllStructures, Structures, testing::ValuesIn(structure_variants()),
                         structure_test_name);

}  // namespace
}  // namespace hitscan::test
