// Every registered structure against the naive reference: closest hit (tie-aware), any hit,
// visibility, on every generator and on the shared scenes, with tmin/tmax as scalars and as
// per-ray arrays, for several leaf sizes; results independent of thread counts and of
// concurrent callers; empty batches.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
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

// Axis-aligned quads at coordinates that are no round numbers, each twice: the second copy
// back to back (same corners, reversed winding), whose float t can differ from the first's by
// an ulp. First the quad of issue 22's reproducer, at z = 3.3.
Scene flat_quads(std::size_t n, std::uint64_t seed) {
  Scene s;
  s.name = "flat_quads";
  const auto quad = [&](Vec3f a, Vec3f b, Vec3f c, Vec3f d) {
    const std::int32_t i = s.add_vertex(a), j = s.add_vertex(b), k = s.add_vertex(c),
                       l = s.add_vertex(d);
    s.add_face(i, j, k), s.add_face(i, k, l);
    s.add_face(i, k, j), s.add_face(i, l, k);
  };
  quad({-10, -10, 3.3f}, {10, -10, 3.3f}, {10, 10, 3.3f}, {-10, 10, 3.3f});
  Rng rng(seed);
  for (std::size_t q = 1; q < n; ++q) {
    const int axis = int(rng.below(3)), u = (axis + 1) % 3, v = (axis + 2) % 3;
    const float h = rng.uniform(-10.0f, 10.0f), u0 = rng.uniform(-10.0f, 8.0f),
                v0 = rng.uniform(-10.0f, 8.0f), su = rng.uniform(0.1f, 2.0f),
                sv = rng.uniform(0.1f, 2.0f);
    const auto corner = [&](float a, float b) {
      float p[3];
      p[axis] = h, p[u] = a, p[v] = b;
      return Vec3f{p[0], p[1], p[2]};
    };
    quad(corner(u0, v0), corner(u0 + su, v0), corner(u0 + su, v0 + sv), corner(u0, v0 + sv));
  }
  return s;
}

// The interval is exactly tmin < t < tmax, t as the triangle test computes it: a hit at t is
// found with tmax = nextafter(t, inf), with tmin = nextafter(t, -inf), and with both, by every
// structure, bitwise as naive. A box's float entry can lie ulps beyond the t of a flat
// triangle inside it, so kernels that cull boxes against the interval itself lost these hits
// and, of two back-to-back faces, kept the farther (issue 22, item 5).
TEST_P(Structures, IntervalEndsExactlyAtTheHit) {
  const Scene scenes[] = {flat_quads(60, 23), random_soup(400, 29), coplanar(150, 31)};
  for (const Scene& scene : scenes) {
    SCOPED_TRACE(scene.name);
    const Mesh mesh = scene.mesh();
    // Rays from random points towards random points of random triangles, and random rays.
    Rays rays = random_rays(scene, 1000, 37);
    Rng rng(41);
    Vec3f lo, hi;
    scene.bounds(lo, hi);
    for (int i = 0; i < 2000; ++i) {
      const std::size_t f = rng.below(std::uint32_t(scene.face_count()));
      float a = rng.uniform(), b = rng.uniform();
      if (a + b > 1.0f) a = 1.0f - a, b = 1.0f - b;
      const Vec3f p0 = scene.corner(f, 0), target = p0 + (scene.corner(f, 1) - p0) * a +
                                                    (scene.corner(f, 2) - p0) * b;
      const Vec3f o = rng.in_box(lo - (hi - lo) * 0.5f, hi + (hi - lo) * 0.5f);
      rays.add(o, (target - o) * rng.uniform(0.25f, 4.0f));
    }
    if (scene.name == "flat_quads")
      rays.add({9.389739f, -1.5433842f, 4.476506f}, {-2.9209085f, -6.053503f, -1.2379847f});
    const Accel naive = Accel::build(mesh, {"naive"});
    const Hits first = intersect(naive, rays.view());
    Rays tight;
    for (std::size_t i = 0; i < rays.size(); ++i) {
      if (!first.found(i)) continue;
      const float t = first.t[i], below = std::nextafter(t, -inf), above = std::nextafter(t, inf);
      tight.add(rays.origin(i), rays.direction(i), rays.tmin[i], above);
      tight.add(rays.origin(i), rays.direction(i), below, rays.tmax[i]);
      tight.add(rays.origin(i), rays.direction(i), below, above);
    }
    ASSERT_GT(tight.size(), 4500u);
    const Hits expected = intersect(naive, tight.view());
    for (std::size_t i = 0; i < tight.size(); ++i)
      ASSERT_TRUE(expected.found(i)) << describe_ray(tight.view(), i);
    const Accel accel = build(mesh);
    EXPECT_TRUE(hits_match(mesh, tight.view(), expected, intersect(accel, tight.view())));
    EXPECT_TRUE(occluded_match(tight.view(), expected, occluded(accel, tight.view())));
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

// The trim of visible(p, q, eps) at an end x, in units of t: eps times the largest |coordinate|
// of x and of the scene's box, over the segment's length (computed here in double).
std::pair<float, float> visible_interval(Vec3f p, Vec3f q, float eps, const Scene& scene) {
  Vec3f lo, hi;
  scene.bounds(lo, hi);
  const auto magnitude = [&](Vec3f x) {
    return std::max({double(max_abs(x)), double(max_abs(lo)), double(max_abs(hi))});
  };
  const double dx = double(q.x) - p.x, dy = double(q.y) - p.y, dz = double(q.z) - p.z;
  const double length = std::sqrt(dx * dx + dy * dy + dz * dz);
  const double t0 = eps * magnitude(p) / length, t1 = 1.0 - eps * magnitude(q) / length;
  return t0 < t1 ? std::pair{float(t0), float(t1)} : std::pair{0.0f, 0.0f};
}

// visible(p, q, eps) is "not occluded on the open segment p + t (q - p)" with both ends
// trimmed as visible_interval says.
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
    for (float eps : {0.0f, 1e-6f, 1e-3f}) {
      SCOPED_TRACE("eps " + std::to_string(eps));
      std::vector<std::uint8_t> vis(n, 7);
      accel.visible(p.data(), q.data(), n, eps, vis.data());
      Rays segments;
      for (std::size_t i = 0; i < n; ++i) {
        const Vec3f a{p[3 * i], p[3 * i + 1], p[3 * i + 2]}, b{q[3 * i], q[3 * i + 1], q[3 * i + 2]};
        const Vec3f d = b - a;
        if (d.x == 0 && d.y == 0 && d.z == 0) {
          segments.add(a, {1, 0, 0}, 0.0f, 0.0f);  // empty
        } else {
          const auto [t0, t1] = visible_interval(a, b, eps, c.scene);
          segments.add(a, d, t0, t1);
        }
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

// The trim follows the magnitude of the coordinates, not the segment's length (issue 22,
// item 9): points on a tilted triangle near (1000, 1000, 1000) see points 1 cm above it, where
// a trim of 1e-4 of the segment (1 um) lies below float spacing (61 um) and they shadowed
// themselves; a blocker 1 cm from the end of a 1 km segment blocks it, where that trim (10 cm)
// hid it.
TEST(Visible, TrimFollowsTheCoordinatesNotTheSegmentLength) {
  const Vec3f c{1000.3f, 999.7f, 1000.1f};
  Scene tilted;
  tilted.add_triangle(c + Vec3f{-1.0f, -0.3f, 0.2f}, c + Vec3f{1.1f, -0.7f, -0.4f},
                      c + Vec3f{0.2f, 1.3f, 0.6f});
  const Vec3f e1 = tilted.corner(0, 1) - tilted.corner(0, 0), e2 = tilted.corner(0, 2) - tilted.corner(0, 0);
  const Vec3f m = cross(e1, e2), n = m * (1.0f / std::sqrt(dot(m, m)));
  std::vector<float> p, q;
  Rng rng(43);
  for (int i = 0; i < 2000; ++i) {
    float a = rng.uniform(), b = rng.uniform();
    if (a + b > 1.0f) a = 1.0f - a, b = 1.0f - b;
    const Vec3f x = tilted.corner(0, 0) + e1 * a + e2 * b, y = x + n * (i % 2 ? 0.01f : -0.01f);
    p.insert(p.end(), {x.x, x.y, x.z});
    q.insert(q.end(), {y.x, y.y, y.z});
  }
  const std::size_t count = p.size() / 3;
  for (const char* structure : {"naive", "bvh8"}) {
    SCOPED_TRACE(structure);
    const Accel accel = Accel::build(tilted.mesh(), {structure});
    std::vector<std::uint8_t> seen(count, 7);
    accel.visible(p.data(), q.data(), count, 1e-6f, seen.data());
    EXPECT_EQ(std::count(seen.begin(), seen.end(), 1), std::ptrdiff_t(count));
    // The old trim, a share of the segment, as an interval: some points shadow themselves.
    Rays old;
    for (std::size_t i = 0; i < count; ++i) {
      const Vec3f x{p[3 * i], p[3 * i + 1], p[3 * i + 2]}, y{q[3 * i], q[3 * i + 1], q[3 * i + 2]};
      old.add(x, y - x, 1e-4f, 1.0f - 1e-4f);
    }
    const auto blocked = occluded(accel, old.view());
    EXPECT_GT(std::count(blocked.begin(), blocked.end(), 1), 0);
  }

  Scene wall;  // a quad across the x axis, 1 cm from the origin
  wall.add_triangle({0.01f, -1, -1}, {0.01f, 1, -1}, {0.01f, 1, 1});
  wall.add_triangle({0.01f, -1, -1}, {0.01f, 1, 1}, {0.01f, -1, 1});
  const float from[] = {0.0f, 0.2f, 0.1f, 1000.0f, 0.2f, 0.1f};
  const float to[] = {1000.0f, 0.2f, 0.1f, 0.0f, 0.2f, 0.1f};
  for (const char* structure : {"naive", "bvh8"}) {
    SCOPED_TRACE(structure);
    const Accel accel = Accel::build(wall.mesh(), {structure});
    std::uint8_t seen[2] = {7, 7};
    accel.visible(from, to, 2, 1e-6f, seen);
    EXPECT_EQ(seen[0], 0);
    EXPECT_EQ(seen[1], 0);
    Rays old;
    old.add({0.0f, 0.2f, 0.1f}, {1000.0f, 0.0f, 0.0f}, 1e-4f, 1.0f - 1e-4f);
    EXPECT_EQ(occluded(accel, old.view())[0], 0);  // the wall lay within the old trim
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
