// dacrt beyond the generic suites (which run both registered variants against naive): the
// recursion itself with extreme settings (split down to single pairs, never split, few or
// many candidate planes, tiny ray samples, caps on depth and on stalled levels, always
// split); triangles lying in the candidate planes and rays running inside them; rays dropped
// from cells behind their closest hit; batches large enough to be cut into several items.
#include <gtest/gtest.h>

#include <cstdint>
#include <string>
#include <vector>

#include "builders/prim_ref.hpp"
#include "expect_hits.hpp"
#include "geometry/triangle.hpp"
#include "hitscan/accel.hpp"
#include "scenes.hpp"
#include "traversal/batch.hpp"
#include "traversal/dacrt.hpp"

namespace hitscan::test {
namespace {

/// Runs one DacrtTracer over all the rays with `config`: closest hits, or any-hit flags.
struct Traced {
  Hits hits;
  std::vector<std::uint8_t> blocked;
  std::vector<std::uint32_t> triangles_tested;  // per ray, closest hit
};

template <typename Policy>
void run_tracer(const Mesh& mesh, const RayBatchView& rays, const DacrtConfig& config,
                const HitBatchView& hits, std::uint8_t* out, std::vector<RayCounters>& work) {
  const std::vector<Triangle> tris = make_triangles(mesh);
  const std::vector<Aabb> boxes = triangle_boxes(mesh);
  std::vector<DacrtRef> refs;
  Aabb bounds;
  for (std::uint32_t i = 0; i < tris.size(); ++i)
    if (!mesh.is_degenerate(i)) refs.push_back({boxes[i], i}), bounds.extend(boxes[i]);
  std::vector<DacrtRay> batch(rays.count);
  for (std::size_t i = 0; i < rays.count; ++i) {
    batch[i].q = ray_query(rays, i);
    batch[i].wr = WatertightRay::make(batch[i].q.org, batch[i].q.dir);
    batch[i].br = BoxRay::make(batch[i].q.org, batch[i].q.dir);
  }
  work.assign(rays.count, RayCounters{});
  DacrtTracer<Policy, RayCounters>(tris, config, batch, work).trace(refs, bounds);
  const CounterBatchView no_counters;  // the counts are read from `work`
  for (std::size_t i = 0; i < rays.count; ++i)
    store_result<Policy>(i, batch[i].q, work[i], hits, out, &no_counters);
}

Traced trace(const Mesh& mesh, const RayBatchView& rays, const DacrtConfig& config) {
  Traced t{Hits(rays.count), std::vector<std::uint8_t>(rays.count, 7), {}};
  std::vector<RayCounters> work;
  run_tracer<AnyHit>(mesh, rays, config, {}, t.blocked.data(), work);
  run_tracer<ClosestHit>(mesh, rays, config, t.hits.view(), nullptr, work);
  for (const RayCounters& c : work) t.triangles_tested.push_back(c.triangles);
  return t;
}

struct NamedConfig {
  std::string name;
  DacrtConfig config;
};

/// Closest and any hit of the recursion with each config against naive (computed once), with
/// the rays' own intervals and with (0, inf).
void expect_matches_naive(const Scene& scene, const Rays& rays,
                          const std::vector<NamedConfig>& configs) {
  const Mesh mesh = scene.mesh();
  const Accel naive = Accel::build(mesh, {"naive"});
  const float t0 = 0.0f, t1 = inf;  // a view keeps references to them
  for (const RayBatchView& view : {rays.view(), rays.view(t0, t1)}) {
    const Hits expected = intersect(naive, view);
    for (const NamedConfig& nc : configs) {
      SCOPED_TRACE(nc.name);
      const Traced got = trace(mesh, view, nc.config);
      EXPECT_TRUE(hits_match(mesh, view, expected, got.hits));
      EXPECT_TRUE(occluded_match(view, expected, got.blocked));
    }
  }
}

std::vector<NamedConfig> extreme_configs() {
  std::vector<NamedConfig> out;
  DacrtConfig c;
  out.push_back({"default", c});
  c.leaf_pairs = 1, c.leaf_triangles = 1;
  out.push_back({"split to single pairs", c});
  c.candidates = 1;
  out.push_back({"one candidate plane", c});
  c.candidates = 32;
  out.push_back({"32 candidate planes", c});
  c.candidates = 8, c.ray_sampling = true, c.samples = 1;
  out.push_back({"sampling 1 ray", c});
  c.samples = 64;
  out.push_back({"sampling 64 rays", c});
  c.max_depth = 2;
  out.push_back({"depth 2", c});
  c.max_depth = 64, c.max_stalls = 0;
  out.push_back({"no stalls", c});
  c = DacrtConfig{};
  c.max_direct = 0;
  out.push_back({"always split", c});
  c = DacrtConfig{};
  c.leaf_pairs = std::size_t(1) << 40;
  out.push_back({"never split", c});
  c = DacrtConfig{};
  c.traversal_cost = 0.0f, c.leaf_pairs = 1, c.leaf_triangles = 1;
  out.push_back({"free traversal", c});
  return out;
}

/// Every k-th ray: sanitizer builds run the recursion some 20x slower.
Rays every(const Rays& rays, std::size_t k) {
  Rays out;
  for (std::size_t i = 0; i < rays.size(); i += k)
    out.add(rays.origin(i), rays.direction(i), rays.tmin[i], rays.tmax[i]);
  return out;
}

TEST(Dacrt, ExtremeSettingsAgreeWithNaive) {
  for (const Case& c : generator_cases()) {
    SCOPED_TRACE(c.scene.name);
    // Overlapping coplanar triangles cannot be told apart by any plane, so the configs that
    // split to single pairs recurse to the depth cap with every pair: there every 8th ray
    // (95% of this test's time with all of them).
    const std::size_t stride = (slow_build ? 8 : 1) * (c.scene.name == "coplanar" ? 8 : 1);
    expect_matches_naive(c.scene, every(c.rays, stride), extreme_configs());
  }
}

// Axis-aligned squares exactly in the candidate planes of the root cell ([0, 9]^3 with 8
// candidates: planes at 1, ..., 8 on every axis), hit by axis-aligned rays through their
// corners and edges and by rays running inside the planes.
TEST(Dacrt, TrianglesAndRaysInSplitPlanes) {
  Scene s;
  s.name = "squares in the candidate planes";
  for (int k = 1; k <= 8; ++k) {
    const float x = float(k);
    const float lo = float(k % 3), hi = 9.0f - float(k % 2);
    s.add_triangle({x, lo, lo}, {x, hi, lo}, {x, hi, hi});
    s.add_triangle({x, lo, lo}, {x, hi, hi}, {x, lo, hi});
    s.add_triangle({lo, x, lo}, {hi, x, lo}, {hi, x, hi});
    s.add_triangle({lo, lo, x}, {hi, lo, x}, {hi, hi, x});
  }
  s.add_triangle({0, 0, 0}, {9, 0, 0}, {0, 9, 9});  // sets the root box to [0, 9]^3
  s.add_triangle({9, 9, 9}, {9, 0, 9}, {0, 9, 0});
  Rays rays;
  for (int a = 0; a <= 18; ++a)
    for (int b = 0; b <= 18; ++b) {
      const float u = 0.5f * float(a), v = 0.5f * float(b);  // on cell edges and corners
      rays.add({-1, u, v}, {1, 0, 0});
      rays.add({10, u, v}, {-1, 0, 0});
      rays.add({u, -1, v}, {0, 1, 0});
      rays.add({u, v, -1}, {0, 0, 1});
      rays.add({float(1 + a % 8), u, -1}, {0, 0.3f, 1});  // inside the plane x = 1 + a % 8
      rays.add({u, float(1 + b % 8), -1}, {0.7f, 0, 1});  // inside y = 1 + b % 8
    }
  expect_matches_naive(s, rays, extreme_configs());
}

// A wall in front of a dense soup: every ray hits the wall first, so the cells behind it,
// entered beyond the hit, must drop the ray (with the soup split away from the wall, a ray
// tests a small fraction of the triangles).
TEST(Dacrt, RaysLeaveTheCellsBehindTheirClosestHit) {
  Scene s = random_soup(4000, 77, 0.05f);  // centres in the unit cube
  s.name = "wall before a soup";
  s.add_triangle({-1, -1, -0.5f}, {2, -1, -0.5f}, {2, 2, -0.5f});
  s.add_triangle({-1, -1, -0.5f}, {2, 2, -0.5f}, {-1, 2, -0.5f});
  Rays rays;
  Rng rng(78);
  for (int i = 0; i < 4000; ++i)
    rays.add(rng.in_box({0, 0, -2}, {1, 1, -1.5f}), {rng.uniform(-0.2f, 0.2f),
                                                        rng.uniform(-0.2f, 0.2f), 1.0f});
  const Mesh mesh = s.mesh();
  for (bool sampling : {false, true}) {
    DacrtConfig config;
    config.ray_sampling = sampling;
    const Traced got = trace(mesh, rays.view(), config);
    const Hits expected = intersect(Accel::build(mesh, {"naive"}), rays.view());
    EXPECT_TRUE(hits_match(mesh, rays.view(), expected, got.hits));
    double tested = 0;
    for (std::uint32_t n : got.triangles_tested) tested += n;
    tested /= double(rays.size());
    EXPECT_LT(tested, 0.02 * double(mesh.triangle_count()))
        << "rays that hit the wall still test the soup behind it";
  }
}

// Batches over one item (4096 rays) are cut into several; the answers must not depend on the
// threads that run them, and must match naive.
TEST(Dacrt, LargeBatchesOverManyItems) {
  const Scene scene = random_soup(3000, 91, 0.05f);
  const Rays rays = random_rays(scene, 3 * 4096 + 17, 92);
  const Mesh mesh = scene.mesh();
  const Hits expected = intersect(Accel::build(mesh, {"naive"}), rays.view());
  for (const char* name : {"dacrt", "dacrt.sampled"}) {
    SCOPED_TRACE(name);
    const Accel accel = Accel::build(mesh, {name});
    const Hits one = intersect(accel, rays.view(), {1});
    EXPECT_TRUE(hits_match(mesh, rays.view(), expected, one));
    EXPECT_TRUE(identical(one, intersect(accel, rays.view(), {2})));
    EXPECT_TRUE(identical(one, intersect(accel, rays.view(), {0})));
    const auto blocked = occluded(accel, rays.view(), {1});
    EXPECT_TRUE(occluded_match(rays.view(), expected, blocked));
    EXPECT_EQ(blocked, occluded(accel, rays.view(), {2}));
  }
}

}  // namespace
}  // namespace hitscan::test
