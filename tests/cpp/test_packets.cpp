// Ray packets of the wide BVHs (bvh4, bvh8, every kernel this CPU runs): coherent batches
// (camera rays in scanline and tile order, shadow rays towards one light, parallel rays,
// rays through the vertices and edges of a closed mesh, ragged per-ray intervals) give the
// hits of naive with packets on and off; the counters show that packets really ran on the
// coherent rays and never on incoherent ones.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include <random>
#include <string>
#include <vector>

#include "expect_hits.hpp"
#include "hitscan/accel.hpp"
#include "scenes.hpp"
#include "traversal/ray_order.hpp"

namespace hitscan::test {
namespace {

std::vector<std::string> packet_variants() {
  std::vector<std::string> out;
  for (const std::string& v : structure_variants()) {
    const std::string s = variant_options(v).structure;
    if (s == "bvh4" || s == "bvh8") out.push_back(v);
  }
  return out;
}

class Packets : public testing::TestWithParam<std::string> {
 protected:
  Accel build(const Mesh& mesh, bool packets, std::uint32_t leaf = 4) const {
    BuildOptions o = variant_options(GetParam(), 0, leaf);
    o.packets = packets;
    return Accel::build(mesh, o);
  }
};

/// Camera rays reordered into 4 x 4 pixel tiles (width and height multiples of 4).
Rays tiled(const Rays& scanline, std::size_t width, std::size_t height) {
  Rays out;
  for (std::size_t ty = 0; ty < height; ty += 4)
    for (std::size_t tx = 0; tx < width; tx += 4)
      for (std::size_t y = ty; y < ty + 4; ++y)
        for (std::size_t x = tx; x < tx + 4; ++x) {
          const std::size_t i = y * width + x;
          out.add(scanline.origin(i), scanline.direction(i), scanline.tmin[i], scanline.tmax[i]);
        }
  return out;
}

/// Segments from the camera rays' hits towards a light above the scene, t in (1e-4, 1).
Rays shadow_rays(const Scene& scene, const Rays& camera, const Hits& hits) {
  Vec3f lo, hi;
  scene.bounds(lo, hi);
  const Vec3f light = (lo + hi) * 0.5f + Vec3f{0.2f, 1.5f, 0.3f} * std::max(hi.y - lo.y, 1e-3f);
  Rays out;
  for (std::size_t i = 0; i < camera.size(); ++i) {
    const Vec3f p = hits.found(i) ? camera.origin(i) + camera.direction(i) * hits.t[i]
                                  : camera.origin(i) + camera.direction(i);
    out.add(p, light - p, 1e-4f, 1.0f);
  }
  return out;
}

struct CoherentCase {
  std::string name;
  Scene scene;
  std::vector<Rays> ray_sets;
};

std::vector<CoherentCase> coherent_cases() {
  std::vector<CoherentCase> cases;
  for (Scene scene : {random_soup(2000, 41), closed_sphere(12), with_degenerates(600, 43),
                      tiny_grid(24, 44)}) {
    const Rays camera = primary_rays(scene, 64, 48);
    const Accel naive = Accel::build(scene.mesh(), {"naive"});
    const Hits hits = intersect(naive, camera.view());
    Rays ragged = camera;  // per-ray intervals: short, empty, open, shifted
    for (std::size_t i = 0; i < ragged.size(); ++i) {
      const float far = hits.found(i) ? hits.t[i] : 3.0f;
      switch (i % 5) {
        case 0: ragged.tmax[i] = far * 0.999f; break;
        case 1: ragged.tmin[i] = 2.0f, ragged.tmax[i] = 1.0f; break;
        case 2: ragged.tmin[i] = far * 0.5f; break;
        case 3: ragged.tmax[i] = far; break;  // open: a hit exactly at tmax does not count
        default: break;
      }
    }
    Rays tight = camera;  // intervals ending an ulp beyond naive's t, or starting an ulp before
    for (std::size_t i = 0; i < tight.size(); ++i) {
      if (!hits.found(i)) continue;
      if (i % 3 != 1) tight.tmax[i] = std::nextafter(hits.t[i], inf);
      if (i % 3 != 0) tight.tmin[i] = std::nextafter(hits.t[i], -inf);
    }
    Rays parallel;
    for (int y = 0; y < 40; ++y)
      for (int x = 0; x < 40; ++x)
        parallel.add({-0.2f + 0.035f * float(x), -0.2f + 0.035f * float(y), -3.0f},
                     {0.05f, 0.1f, 1.0f});
    cases.push_back({scene.name, scene,
                     {camera, tiled(camera, 64, 48), shadow_rays(scene, camera, hits), ragged,
                      tight, parallel}});
  }
  return cases;
}

const std::vector<CoherentCase>& cases() {
  static const std::vector<CoherentCase> c = coherent_cases();
  return c;
}

TEST_P(Packets, CoherentRaysMatchNaiveWithAndWithoutPackets) {
  for (const CoherentCase& c : cases()) {
    SCOPED_TRACE(c.name);
    const Mesh mesh = c.scene.mesh();
    // naive's answers once per ray set, for every leaf size (naive is most of the time here)
    const Accel naive = Accel::build(mesh, {"naive"});
    std::vector<Hits> expected;
    std::vector<std::vector<std::uint8_t>> blocked;
    for (const Rays& set : c.ray_sets) {
      expected.push_back(intersect(naive, set.view()));
      blocked.push_back(occluded(naive, set.view()));
    }
    for (std::uint32_t leaf : {1u, 4u, 13u}) {
      SCOPED_TRACE("max_leaf_size " + std::to_string(leaf));
      const Accel on = build(mesh, true, leaf), off = build(mesh, false, leaf);
      for (std::size_t k = 0; k < c.ray_sets.size(); ++k) {
        SCOPED_TRACE("ray set " + std::to_string(k));
        const RayBatchView rays = c.ray_sets[k].view();
        EXPECT_TRUE(hits_match(mesh, rays, expected[k], intersect(on, rays)));
        EXPECT_TRUE(hits_match(mesh, rays, expected[k], intersect(off, rays)));
        EXPECT_EQ(occluded(on, rays), blocked[k]);
        EXPECT_EQ(occluded(off, rays), blocked[k]);
      }
    }
  }
}

// Packets of rays aimed exactly at the vertices and edges of a closed cube: shared edges are
// decided in double lane by lane, and no ray may slip through.
TEST_P(Packets, RaysThroughVerticesAndEdgesOfAClosedMeshAllHit) {
  const Scene cube = closed_cube(8);  // vertices on multiples of 0.25, exact in float
  const Mesh mesh = cube.mesh();
  for (const Vec3f dir : {Vec3f{0, 0, 1}, Vec3f{0.25f, 0.5f, 1.0f}, Vec3f{-0.5f, 0.25f, 1.0f}}) {
    Rays rays;
    for (int i = 1; i < 16; ++i)
      for (int j = 1; j < 16; ++j) {
        const Vec3f target{-1.0f + 0.125f * float(i), -1.0f + 0.125f * float(j), -1.0f};
        rays.add(target - dir * 2.0f, dir);  // crosses z = -1 at t = 2 exactly
      }
    const Hits expected = intersect(Accel::build(mesh, {"naive"}), rays.view());
    const Hits got = intersect(build(mesh, true), rays.view());
    EXPECT_TRUE(hits_match(mesh, rays.view(), expected, got));
    for (std::size_t i = 0; i < rays.size(); ++i) {
      ASSERT_TRUE(got.found(i)) << describe_ray(rays.view(), i);
      EXPECT_EQ(got.t[i], 2.0f) << describe_ray(rays.view(), i);
    }
  }
}

// The per-ray counters follow the path each ray took: with packets, a ray's nodes are visited
// in its packet's order, so on coherent rays some counts differ from the single-ray run; on
// incoherent rays no group of 16 shares its direction signs, so the counts are identical.
TEST_P(Packets, PacketsRunOnCoherentRaysOnly) {
  const CoherentCase& c = cases().front();
  const Mesh mesh = c.scene.mesh();
  const Accel on = build(mesh, true), off = build(mesh, false);
  const auto counts = [](const Accel& a, const Rays& r) {
    std::vector<std::uint32_t> nodes(r.size()), boxes(r.size()), tris(r.size());
    Hits h(r.size());
    a.intersect_counted(r.view(), h.view(), {nodes.data(), boxes.data(), tris.data()});
    nodes.insert(nodes.end(), tris.begin(), tris.end());
    return nodes;
  };
  EXPECT_NE(counts(on, c.ray_sets[0]), counts(off, c.ray_sets[0]))
      << "camera rays never travelled as packets";
  const Rays incoherent = random_rays(c.scene, 3000, 45);
  EXPECT_EQ(counts(on, incoherent), counts(off, incoherent))
      << "incoherent rays were grouped into packets";
}

// Rays from a small cluster of origins in every direction (diffuse bounces from neighbouring
// pixels): groups of 16 span all octants and axes, so they travel as mixed packets, with
// per-lane planes and the leaves tested ray by ray. Same hits as naive, ragged intervals
// included; the counters show the mixed packets ran.
TEST_P(Packets, MixedOctantRaysFromCloseOriginsMatchNaive) {
  for (Scene scene : {random_soup(2000, 51), closed_sphere(12), with_degenerates(600, 52)}) {
    SCOPED_TRACE(scene.name);
    Vec3f lo, hi;
    scene.bounds(lo, hi);
    const Vec3f centre = (lo + hi) * 0.5f, side = hi - lo;
    std::mt19937 rng(53);
    std::uniform_real_distribution<float> unit(-1.0f, 1.0f);
    Rays rays;
    for (int i = 0; i < 4000; ++i) {
      const Vec3f o{centre.x + 0.02f * side.x * unit(rng), centre.y + 0.02f * side.y * unit(rng),
                    centre.z + 0.02f * side.z * unit(rng)};
      Vec3f d{unit(rng), unit(rng), unit(rng)};
      if (i % 7 == 0) d.y = 0.0f;  // a zero component: infinite inverse in one lane
      if (d.x == 0 && d.y == 0 && d.z == 0) d.x = 1.0f;
      const float t1 = i % 5 == 0 ? 0.05f * float(1 + i % 3) * side.x : inf;
      rays.add(o, d, i % 11 == 0 ? 1e-3f : 0.0f, t1);
    }
    const Mesh mesh = scene.mesh();
    const Accel naive = Accel::build(mesh, {"naive"});
    const Hits expected = intersect(naive, rays.view());
    const auto blocked = occluded(naive, rays.view());
    for (std::uint32_t leaf : {1u, 4u, 13u}) {
      SCOPED_TRACE("max_leaf_size " + std::to_string(leaf));
      const Accel on = build(mesh, true, leaf);
      EXPECT_TRUE(hits_match(mesh, rays.view(), expected, intersect(on, rays.view())));
      EXPECT_EQ(occluded(on, rays.view()), blocked);
    }
    const Accel on = build(mesh, true), off = build(mesh, false);
    std::vector<std::uint32_t> nodes_on(rays.size()), nodes_off(rays.size());
    Hits h(rays.size());
    on.intersect_counted(rays.view(), h.view(), {nodes_on.data(), nullptr, nullptr});
    off.intersect_counted(rays.view(), h.view(), {nodes_off.data(), nullptr, nullptr});
    EXPECT_NE(nodes_on, nodes_off) << "rays from close origins never travelled as packets";
  }
}

/// Diffuse bounces as a renderer makes them: origins on a surface in scanline order (each
/// a small step from the previous), directions over the whole sphere, some intervals ragged,
/// some rays leaving a triangle (exclude_prim).
Rays diffuse_bounces(const Scene& scene, std::size_t count, std::uint64_t seed,
                     std::vector<std::int32_t>& exclude) {
  Vec3f lo, hi;
  scene.bounds(lo, hi);
  const Vec3f side = hi - lo;
  std::mt19937 rng{std::uint32_t(seed)};
  std::uniform_real_distribution<float> unit(-1.0f, 1.0f);
  Rays rays;
  exclude.assign(count, invalid_prim);
  const std::size_t row = 128;
  for (std::size_t i = 0; i < count; ++i) {
    const float x = float(i % row) / float(row), y = float(i / row) / float(count / row + 1);
    const Vec3f o{lo.x + side.x * (0.2f + 0.6f * x), lo.y + side.y * (0.2f + 0.6f * y),
                  lo.z + side.z * 0.5f};
    Vec3f d{unit(rng), unit(rng), unit(rng)};
    if (d.x == 0 && d.y == 0 && d.z == 0) d.x = 1.0f;
    const float t1 = i % 5 == 0 ? 0.1f * side.x : inf;
    rays.add(o, d, i % 11 == 0 ? 1e-3f : 0.0f, t1);
    if (i % 3 == 0) exclude[i] = std::int32_t(i % scene.face_count());
  }
  return rays;
}

// Batches of diffuse bounces are traced window by window in another order
// (traversal/ray_order.hpp) and answered in the caller's: the same hits as naive, with
// excluded triangles, and with the counters of each ray at its own index. On one thread the
// whole batch is one range, cut into reordered windows; on all threads this batch's chunks
// (count / 32 rays) are below ray_order_min_rays, so that run checks the plain path on the
// same rays.
TEST_P(Packets, ReorderedDiffuseBouncesAnswerInTheCallersOrder) {
  for (Scene scene : {random_soup(2000, 61), closed_sphere(12), with_degenerates(600, 62)}) {
    SCOPED_TRACE(scene.name);
    std::vector<std::int32_t> exclude;
    const Rays rays = diffuse_bounces(scene, 9000, 63, exclude);
    RayBatchView view = rays.view();
    Vec3f lo, hi;
    scene.bounds(lo, hi);
    ASSERT_TRUE(worth_reordering(view, 0, view.count, {lo, hi})) << "the test rays would not be reordered";
    const Mesh mesh = scene.mesh();
    const Accel naive = Accel::build(mesh, {"naive"});
    const Accel on = build(mesh, true), off = build(mesh, false);
    for (bool excluding : {false, true}) {
      view.exclude_prim = excluding ? exclude.data() : nullptr;
      const Hits expected = intersect(naive, view);
      const auto blocked = occluded(naive, view);
      for (unsigned threads : {1u, 0u}) {
        SCOPED_TRACE("threads " + std::to_string(threads) + (excluding ? ", excluding" : ""));
        EXPECT_TRUE(hits_match(mesh, view, expected, intersect(on, view, {threads})));
        EXPECT_EQ(occluded(on, view, {threads}), blocked);
      }
    }
    // A ray's counters land at its index: the single-ray run counts the same work for a ray
    // traced alone, so the counts agree wherever packets did not form, and rays that miss the
    // root box count one box and nothing else in both.
    view.exclude_prim = nullptr;
    std::vector<std::uint32_t> boxes_on(rays.size()), boxes_off(rays.size());
    std::vector<std::uint32_t> nodes_on(rays.size()), nodes_off(rays.size());
    Hits h(rays.size());
    on.intersect_counted(view, h.view(), {nodes_on.data(), boxes_on.data(), nullptr}, {1});
    off.intersect_counted(view, h.view(), {nodes_off.data(), boxes_off.data(), nullptr}, {1});
    std::size_t same = 0;
    for (std::size_t i = 0; i < rays.size(); ++i) {
      same += nodes_on[i] == nodes_off[i];
      EXPECT_EQ(nodes_on[i] == 0, nodes_off[i] == 0) << describe_ray(view, i);
    }
    EXPECT_GT(same, rays.size() / 2) << "counters written to other rays' indices";
    EXPECT_NE(nodes_on, nodes_off) << "the reordered rays never travelled as packets";
  }
}

TEST_P(Packets, StatsSayWhetherPacketsAreOn) {
  const Mesh mesh = cases().front().scene.mesh();
  EXPECT_EQ(build(mesh, true).stats().extra.at("packets"), 1.0);
  EXPECT_EQ(build(mesh, false).stats().extra.at("packets"), 0.0);
}

// Only diffuse-like batches are reordered, and the order is a permutation grouping the
// rays by octant, then by dominant axis, then by cell, keeping the given order within a cell.
TEST(RayOrder, ReordersDiffuseBouncesOnlyIntoAStablePermutationByOctantAxisAndCell) {
  const Scene scene = random_soup(2000, 71);
  Vec3f lo, hi;
  scene.bounds(lo, hi);
  const Aabb box{lo, hi};
  std::vector<std::int32_t> exclude;
  const Rays diffuse = diffuse_bounces(scene, 5000, 72, exclude);
  const Rays camera = primary_rays(scene, 80, 64), random = random_rays(scene, 5000, 73);
  EXPECT_TRUE(worth_reordering(diffuse.view(), 0, diffuse.size(), box));
  EXPECT_FALSE(worth_reordering(camera.view(), 0, camera.size(), box)) << "coherent directions";
  EXPECT_FALSE(worth_reordering(random.view(), 0, random.size(), box)) << "origins far apart";
  EXPECT_FALSE(worth_reordering(diffuse.view(), 0, ray_order_min_rays - 1, box)) << "too few";

  const RayBatchView view = diffuse.view();
  std::vector<std::uint32_t> order;
  reorder_rays(view, 1000, 5000, box, order);
  ASSERT_EQ(order.size(), 4000u);
  std::vector<std::uint32_t> sorted = order;
  std::sort(sorted.begin(), sorted.end());
  for (std::uint32_t k = 0; k < 4000; ++k) ASSERT_EQ(sorted[k], k) << "not a permutation";
  const auto octant = [&](std::uint32_t k) {
    const Vec3f d = view.direction(1000 + k);
    return int(std::signbit(d.x)) | int(std::signbit(d.y)) << 1 | int(std::signbit(d.z)) << 2;
  };
  const auto axis = [&](std::uint32_t k) {
    const Vec3f d = view.direction(1000 + k);
    return largest_axis({std::abs(d.x), std::abs(d.y), std::abs(d.z)});
  };
  std::size_t runs = 1;
  for (std::size_t k = 1; k < order.size(); ++k) {
    ASSERT_LE(octant(order[k - 1]), octant(order[k])) << "octants out of order at " << k;
    const Vec3f a = view.origin(1000 + order[k - 1]), b = view.origin(1000 + order[k]);
    if (octant(order[k - 1]) == octant(order[k]) && axis(order[k - 1]) == axis(order[k]) &&
        a.x == b.x && a.y == b.y) {
      EXPECT_LT(order[k - 1], order[k]) << "equal keys out of their given order";
    }
    runs += octant(order[k - 1]) != octant(order[k]);
  }
  EXPECT_EQ(runs, 8u) << "one run per octant";
}

INSTANTIATE_TEST_SUITE_P(WideStructures, Packets, testing::ValuesIn(packet_variants()),
                         structure_test_name);

}  // namespace
}  // namespace hitscan::test
