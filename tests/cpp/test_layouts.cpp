// Layout invariants after every builder: Bvh2::validate() (each triangle referenced exactly
// once, child boxes inside the parent's, leaf boxes around their triangles) on every generator,
// for several leaf sizes, bin counts and thread counts; depth within the kernels' stack on
// adversarial inputs; trees independent of the thread count; the SAH quality of the builders
// relative to each other; and validate() itself can fail.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <string>
#include <vector>

#include "builders/binned_sah.hpp"
#include "builders/binning.hpp"
#include "builders/median.hpp"
#include "builders/prim_ref.hpp"
#include "builders/sweep_sah.hpp"
#include "expect_hits.hpp"
#include "hitscan/accel.hpp"
#include "layouts/bvh2.hpp"
#include "metrics/tree_quality.hpp"
#include "parallel/thread_pool.hpp"
#include "same_tree.hpp"
#include "scenes.hpp"
#include "traversal/bvh2.hpp"

namespace hitscan::test {
namespace {

Bvh2 build_median_tree(const Mesh& mesh, std::uint32_t leaf, unsigned threads) {
  std::vector<PrimRef> refs = make_prim_refs(triangle_boxes(mesh));
  return build_median(refs, {leaf, threads}, ThreadPool::global());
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

// ---- SAH builders ---------------------------------------------------------------------

struct SahParams {
  std::uint32_t min_leaf = 1, max_leaf = 4, bins = 16;
  unsigned threads = 1;
  SahCosts costs{};
};

std::string describe(const SahParams& p) {
  return "min_leaf " + std::to_string(p.min_leaf) + " max_leaf " + std::to_string(p.max_leaf) +
         " bins " + std::to_string(p.bins) + " threads " + std::to_string(p.threads) +
         " costs " + std::to_string(p.costs.node) + "/" + std::to_string(p.costs.triangle);
}

Bvh2 build_sweep_tree(const std::vector<Aabb>& boxes, const SahParams& p) {
  std::vector<PrimRef> refs = make_prim_refs(boxes);
  return build_sweep_sah(refs, {p.min_leaf, p.max_leaf, p.costs, p.threads}, ThreadPool::global());
}
Bvh2 build_binned_tree(const std::vector<Aabb>& boxes, const SahParams& p) {
  std::vector<PrimRef> refs = make_prim_refs(boxes);
  return build_binned_sah(refs, {p.bins, p.min_leaf, p.max_leaf, p.costs, p.threads},
                          ThreadPool::global());
}

using SahBuild = std::function<Bvh2(const std::vector<Aabb>&, const SahParams&)>;
struct NamedBuilder {
  const char* name;
  SahBuild build;
};
const NamedBuilder sah_builders[] = {{"sweep", build_sweep_tree}, {"binned", build_binned_tree}};

// The SAH builders' own rules on top of expect_well_formed: a node of min_leaf_size or fewer
// primitives is never split, so every inner node holds more than min_leaf_size.
void expect_sah_well_formed(const Bvh2& bvh, const SahParams& p, std::size_t prims) {
  expect_well_formed(bvh, p.max_leaf, prims);
  std::vector<std::size_t> below(bvh.nodes.size(), 0);
  for (std::size_t i = bvh.nodes.size(); i-- > 0;) {  // children follow their parent
    const Bvh2Node& n = bvh.nodes[i];
    below[i] = n.is_leaf() ? n.count : below[i + 1] + below[n.index];
  }
  std::size_t bad = 0;
  for (std::size_t i = 0; i < bvh.nodes.size(); ++i)
    if (!bvh.nodes[i].is_leaf() && below[i] <= p.min_leaf) ++bad;
  EXPECT_EQ(bad, 0u) << "inner nodes holding min_leaf_size or fewer primitives";
}

TEST(SahBuilders, ValidOnEveryGenerator) {
  std::vector<SahParams> params;
  for (auto [lo, hi] : {std::pair{1u, 1u}, {1u, 2u}, {1u, 4u}, {2u, 4u}, {4u, 4u}, {1u, 8u},
                        {3u, 16u}, {1u, 1000u}})
    params.push_back({lo, hi, 16});
  for (std::uint32_t bins : {2u, 3u, 7u, 64u, 4096u}) params.push_back({1, 4, bins});
  params.push_back({1, 4, 16, 1, {0.0f, 1.0f}});   // free traversal: split all the way down
  params.push_back({1, 8, 16, 1, {20.0f, 1.0f}});  // dear traversal: leaves as big as allowed
  for (const Case& c : generator_cases()) {
    const Mesh mesh = c.scene.mesh();
    const auto boxes = triangle_boxes(mesh);
    for (const NamedBuilder& b : sah_builders) {
      for (SahParams p : params) {
        if (std::string(b.name) == "sweep" && p.bins != 16) continue;  // sweep has no bins
        for (unsigned threads : {1u, 2u}) {
          p.threads = threads;
          SCOPED_TRACE(c.scene.name + " " + b.name + " " + describe(p));
          const Bvh2 bvh = b.build(boxes, p);
          EXPECT_EQ(bvh.validate(mesh.triangle_count(), boxes), "");
          expect_sah_well_formed(bvh, p, mesh.triangle_count());
        }
      }
    }
  }
}

// Inputs that make a greedy SAH split peel off one primitive at a time, or find no split at
// all: the builders must fall back to splits that keep the depth within bvh2_max_depth.
Scene identical_triangles(std::size_t n) {
  Scene s;
  s.name = "identical";
  for (std::size_t i = 0; i < n; ++i) s.add_triangle({0, 0, 0}, {1, 0, 0.5f}, {0, 1, 0.25f});
  return s;
}
Scene same_centroid(std::size_t n, std::uint64_t seed) {
  // Different triangles whose boxes are all centred on (1, 2, 3).
  Rng rng(seed);
  Scene s;
  s.name = "same_centroid";
  const Vec3f c{1, 2, 3};
  for (std::size_t i = 0; i < n; ++i) {
    const float a = 0.25f * float(1 + rng.below(8)), b = 0.25f * float(1 + rng.below(8)),
                d = 0.25f * float(1 + rng.below(8));
    s.add_triangle(c + Vec3f{-a, -b, -d}, c + Vec3f{a, 0, d}, c + Vec3f{0, b, 0});
  }
  return s;
}
// The areas stay finite in float (extents below 1e18): beyond about 1.8e19 a box's area
// overflows, every SAH cost becomes inf or NaN and the builders fall back to median splits,
// which would hide what these scenes are for.
Scene exponential(std::size_t n, float ratio) {
  // Triangle i at x = ratio^i with a size proportional to it: SAH splits cut off the largest
  // few at every level.
  Scene s;
  s.name = "exponential";
  float x = 1.0f;
  for (std::size_t i = 0; i < n; ++i, x *= ratio)
    s.add_triangle({x, 0, 0}, {x * 1.1f, x * 0.1f, 0}, {x, 0, x * 0.1f});
  return s;
}
Scene exponential_on_axes() {
  // Triangles centred at (2.5^j, 0, 0), (0, 2.5^j, 0) and (0, 0, 2.5^j), j = 0..44, each of a
  // size proportional to 2.5^j. With 2 bins, on every axis the largest centroid falls in the
  // upper bin alone (the next is 2.5 times smaller) and all others in the lower one, so every
  // binned split cuts off one triangle: a chain of 135 unless the depth guard steps in.
  Scene s;
  s.name = "exponential_on_axes";
  float x = 1.0f;
  for (int j = 0; j <= 44; ++j, x *= 2.5f)
    for (int axis = 0; axis < 3; ++axis) {
      const float a = 0.1f * x;
      float c[3] = {0, 0, 0}, u[3] = {0, 0, 0}, v[3] = {0, 0, 0};
      c[axis] = x;
      u[(axis + 1) % 3] = a, v[(axis + 2) % 3] = a;
      // Box [c - a, c + a] across the axis: centroid exactly c.
      s.add_triangle({c[0] - u[0] - v[0], c[1] - u[1] - v[1], c[2] - u[2] - v[2]},
                     {c[0] + u[0], c[1] + u[1], c[2] + u[2]},
                     {c[0] + v[0], c[1] + v[1], c[2] + v[2]});
    }
  return s;
}
Scene exponential_clusters(std::size_t n) {
  // Exponentially spaced clusters of seven identical triangles, each far from the next.
  Scene s;
  s.name = "exponential_clusters";
  float x = 1.0f;
  for (std::size_t i = 0; i < n; ++i) {
    if (i % 7 == 0) x *= 2.0f;
    s.add_triangle({x, 0, 0}, {x * 1.01f, 1, 0}, {x, 0, 1});
  }
  return s;
}
Scene tiny_offsets(std::size_t n) {
  // Centroids spread by only a few denormals along x (and equal along y and z): the centroid
  // extent is far below what a bin width can resolve in float.
  Scene s;
  s.name = "tiny_offsets";
  for (std::size_t i = 0; i < n; ++i) {
    const float x = float(i % 5) * 1e-45f;
    s.add_triangle({x, 0, 0}, {x, 1, 0}, {x, 0, 1});
  }
  return s;
}

TEST(SahBuilders, DepthBoundedOnAdversarialInputs) {
  const std::vector<Scene> scenes = {identical_triangles(3000), same_centroid(2000, 41),
                                     exponential(60, 2.0f),     exponential(150, 1.3f),
                                     exponential_clusters(400), exponential_on_axes(),
                                     tiny_offsets(500)};
  for (const Scene& scene : scenes) {
    const Mesh mesh = scene.mesh();
    const auto boxes = triangle_boxes(mesh);
    for (const NamedBuilder& b : sah_builders) {
      for (auto [leaf, bins] : {std::pair{1u, 16u}, {4u, 16u}, {1u, 2u}, {3u, 2u}}) {
        if (std::string(b.name) == "sweep" && bins != 16) continue;  // sweep has no bins
        for (unsigned threads : {1u, 2u}) {
          const SahParams p{1, leaf, bins, threads};
          SCOPED_TRACE(scene.name + " " + b.name + " " + describe(p));
          const Bvh2 bvh = b.build(boxes, p);
          EXPECT_EQ(bvh.validate(mesh.triangle_count(), boxes), "");
          expect_sah_well_formed(bvh, p, mesh.triangle_count());
          EXPECT_LE(bvh.depth(), bvh2_max_depth);
          EXPECT_EQ(tree_shape(bvh).max_depth, bvh.depth());
        }
      }
    }
  }
}

// The same, big enough for the parallel paths (subtrees from 4096 primitives, binning from
// 65536), through the registered structures: the traversal's fixed stack must hold.
TEST(SahBuilders, DepthBoundedOnLargeAdversarialInputs) {
  const Scene scene = identical_triangles(70000);
  const Mesh mesh = scene.mesh();
  const auto boxes = triangle_boxes(mesh);
  for (const NamedBuilder& b : sah_builders) {
    SCOPED_TRACE(b.name);
    const Bvh2 bvh = b.build(boxes, {1, 2, 16, 2});
    EXPECT_EQ(bvh.validate(mesh.triangle_count(), boxes), "");
    EXPECT_LE(bvh.depth(), bvh2_max_depth);
  }
  // Rays through the stack of 70000 coincident triangles. (Not stats(): EPO is quadratic on
  // coincident triangles, each one lies inside every node's box.)
  Rays rays;
  for (int i = 0; i < 16; ++i) {
    const float u = 0.05f * float(i % 4) + 0.1f, v = 0.05f * float(i / 4) + 0.1f;
    rays.add({u, v, 5.0f}, {0.01f * float(i), -0.02f, -1.0f});
    rays.add({u, v, 5.0f}, {0, 1, 0});  // misses
  }
  const Hits expected = intersect(Accel::build(mesh, {"naive"}), rays.view());
  for (const std::string name : {"bvh2.sweep", "bvh2.binned"}) {
    SCOPED_TRACE(name);
    const Accel accel = Accel::build(mesh, {name, 0, 1});
    EXPECT_TRUE(hits_match(mesh, rays.view(), expected, intersect(accel, rays.view())));
  }
}

// Above both builders' parallel thresholds (4096 primitives for subtrees, 65536 for binning
// one node): the tree must not depend on the thread count, byte for byte.
TEST(SahBuilders, ParallelBuildIsValidAndIdentical) {
  const Mesh mesh = random_soup(70000, 43, 0.02f).mesh();
  const auto boxes = triangle_boxes(mesh);
  for (const NamedBuilder& b : sah_builders) {
    for (std::uint32_t leaf : {1u, 4u}) {
      SahParams p{1, leaf, 16, 1};
      SCOPED_TRACE(std::string(b.name) + " " + describe(p));
      const Bvh2 one = b.build(boxes, p);
      p.threads = 2;
      const Bvh2 two = b.build(boxes, p);
      p.threads = 0;
      const Bvh2 all = b.build(boxes, p);
      EXPECT_EQ(one.validate(mesh.triangle_count(), boxes), "");
      EXPECT_EQ(two.validate(mesh.triangle_count(), boxes), "");
      expect_sah_well_formed(two, p, mesh.triangle_count());
      EXPECT_TRUE(same_tree(one, two));
      EXPECT_TRUE(same_tree(one, all));
    }
  }
}

// Triangle i centred at (i, p(i), q(i)) for permutations p and q of 0..n-1, small enough not to
// touch: every centroid coordinate is a distinct integer on every axis.
Scene permuted_lattice(std::size_t n, std::uint64_t seed) {
  Rng rng(seed);
  std::vector<std::uint32_t> p(n), q(n);
  for (std::size_t i = 0; i < n; ++i) p[i] = q[i] = std::uint32_t(i);
  for (std::size_t i = n; i-- > 1;) {  // Fisher-Yates
    std::swap(p[i], p[rng.below(std::uint32_t(i + 1))]);
    std::swap(q[i], q[rng.below(std::uint32_t(i + 1))]);
  }
  Scene s;
  s.name = "permuted_lattice";
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3f c{float(i), float(p[i]), float(q[i])};
    // Box [-a, a] x [-b, b] x [-d, d] around c, so the centroid is exactly c; sizes vary so
    // that the areas differ.
    const float a = 0.125f * float(1 + rng.below(3)), b = 0.125f * float(1 + rng.below(3)),
                d = 0.125f * float(1 + rng.below(3));
    s.add_triangle(c + Vec3f{-a, -b, -d}, c + Vec3f{a, 0, d}, c + Vec3f{0, b, 0});
  }
  return s;
}

// Why binned must equal sweep here: in any node, the centroids are distinct integers on every
// axis, so they differ by at least 1, while the node's centroid extent is at most n - 1 < K: a
// bin is narrower than 1 and every centroid falls in a bin of its own. The planes between
// non-empty bins are then exactly the splits between consecutive sorted centroids that the
// sweep evaluates, with the same primitive sets on each side, hence the same boxes (min/max is
// exact) and the same float costs, visited in the same order (axis 0..2, left to right, first
// strict minimum kept). Both builders then make the same split at every node and the same
// leaf decisions, so the trees have the same node boxes and the same SAH cost.
TEST(SahBuilders, BinnedWithABinPerCentroidEqualsSweep) {
  for (std::size_t n : {64u, 100u, 137u, 200u}) {
    const Mesh mesh = permuted_lattice(n, 44 + n).mesh();
    const auto boxes = triangle_boxes(mesh);
    for (std::uint32_t bins : {std::uint32_t(n), std::uint32_t(2 * n + 1), 4096u}) {
      for (auto [lo, hi] : {std::pair{1u, 1u}, {1u, 4u}, {2u, 8u}}) {
        const SahParams p{lo, hi, bins, 1};
        SCOPED_TRACE("n " + std::to_string(n) + " " + describe(p));
        const Bvh2 sweep = build_sweep_tree(boxes, p), binned = build_binned_tree(boxes, p);
        ASSERT_EQ(binned.validate(n, boxes), "");
        const double a = sah_cost(sweep, {}), b = sah_cost(binned, {});
        EXPECT_NEAR(b / a, 1.0, 1e-5) << "sweep " << a << " binned " << b;
        EXPECT_EQ(sweep.nodes.size(), binned.nodes.size());
        EXPECT_EQ(tree_shape(sweep).leaf_size_histogram, tree_shape(binned).leaf_size_histogram);
      }
    }
    // Far fewer bins than centroids: several centroids share a bin; still a valid tree.
    const Bvh2 coarse = build_binned_tree(boxes, {1, 4, 4, 1});
    EXPECT_EQ(coarse.validate(n, boxes), "");
  }
}

// The AVX2 binning pass (each bin's corners as one [lo, -hi] vector) fills the bins bitwise as
// the 4-wide one does, with and without the second set of bins, signed zeros and refs that
// share boxes included. Without AVX2 the build never takes it.
TEST(SahBuilders, Avx2BinningEqualsTheSseLoop) {
#if defined(__x86_64__) || defined(__i386__)
  if (!__builtin_cpu_supports("avx2")) GTEST_SKIP() << "no AVX2 on this CPU";
  const Mesh mesh = random_soup(700, 17).mesh();
  std::vector<PrimRef> refs = make_prim_refs(mesh);
  // Boxes at +-0 and repeated boxes: min and max must settle ties as minps/maxps do.
  for (std::size_t i = 0; i < 40; ++i) {
    refs[i].box = {{-0.0f, 0.0f, -0.0f}, {0.0f, -0.0f, 0.5f}};
    refs[i].centroid = refs[i].box.centroid();
    refs[i + 40] = refs[i % 7 + 100];
  }
  Aabb box, centroids;
  ref_bounds(refs, 0, refs.size(), box, centroids);
  for (std::uint32_t k : {2u, 16u, 33u}) {
    for (const std::size_t n : {std::size_t(7), refs.size()}) {
      SCOPED_TRACE("k " + std::to_string(k) + " refs " + std::to_string(n));
      const BinMapping3 map(centroids, k);
      for (const bool two_sets : {false, true}) {
        std::vector<Bin> a(3 * k), b(3 * k), a2(3 * k), b2(3 * k);
        bin_refs_sse(refs, 0, n, map, a.data(), two_sets ? a2.data() : nullptr);
        bin_refs_avx2(refs, 0, n, map, b.data(), two_sets ? b2.data() : nullptr, 3 * k);
        for (std::size_t i = 0; i < 3 * k; ++i)
          for (const auto& [x, y] : {std::pair{&a[i], &b[i]}, {&a2[i], &b2[i]}}) {
            EXPECT_EQ(x->count, y->count) << "bin " << i;
            for (int lane = 0; lane < 3; ++lane) {
              EXPECT_EQ(std::signbit(x->box.lo[lane]), std::signbit(y->box.lo[lane]));
              EXPECT_EQ(std::signbit(x->box.hi[lane]), std::signbit(y->box.hi[lane]));
              EXPECT_EQ(x->box.lo[lane], y->box.lo[lane]) << "bin " << i << " lane " << lane;
              EXPECT_EQ(x->box.hi[lane], y->box.hi[lane]) << "bin " << i << " lane " << lane;
            }
          }
      }
    }
  }
#else
  GTEST_SKIP() << "x86 only";
#endif
}

// Nodes of up to sweep_threshold primitives take the exact sweep: with a threshold covering
// the whole lattice, even 2 bins give the sweep builder's tree (same cost, same shape), while
// the bins alone (threshold 0) give other trees. Bins as coarse as 2 make a wrong sweep show.
TEST(SahBuilders, SmallNodeSweepIsExact) {
  int bins_differ = 0;
  for (std::size_t n : {5u, 12u, 16u, 31u}) {
    const Mesh mesh = permuted_lattice(n, 90 + n).mesh();
    const auto boxes = triangle_boxes(mesh);
    for (auto [lo, hi] : {std::pair{1u, 1u}, {1u, 4u}}) {
      SCOPED_TRACE("n " + std::to_string(n) + " leaves " + std::to_string(lo) + ".." +
                   std::to_string(hi));
      const Bvh2 sweep = build_sweep_tree(boxes, {lo, hi, 16, 1});
      BinnedSahConfig config{2, lo, hi, {}, 1};
      config.sweep_threshold = std::uint32_t(n);
      std::vector<PrimRef> refs = make_prim_refs(boxes);
      const Bvh2 swept = build_binned_sah(refs, config, ThreadPool::global());
      config.sweep_threshold = 0;
      refs = make_prim_refs(boxes);
      const Bvh2 binned = build_binned_sah(refs, config, ThreadPool::global());
      ASSERT_EQ(swept.validate(n, boxes), "");
      ASSERT_EQ(binned.validate(n, boxes), "");
      expect_sah_well_formed(swept, {lo, hi, 2, 1}, n);
      const double a = sah_cost(sweep, {}), b = sah_cost(swept, {}), c = sah_cost(binned, {});
      EXPECT_NEAR(b / a, 1.0, 1e-5) << "sweep " << a << " swept binned " << b;
      EXPECT_EQ(sweep.nodes.size(), swept.nodes.size());
      EXPECT_EQ(tree_shape(sweep).leaf_size_histogram, tree_shape(swept).leaf_size_histogram);
      bins_differ += std::fabs(c / b - 1.0) > 1e-4;
    }
  }
  EXPECT_GT(bins_differ, 0) << "the threshold must change the path taken";
}

// On the shared scenes (real meshes): the full sweep finds a lower SAH cost than the median
// split, and 16 bins come within 5% of the full sweep. Also valid, bounded and identical for
// any thread count on real data.
void check_sah_quality(const std::string& file) {
  const auto path = shared_scene_path(file);
  if (!path) GTEST_SKIP() << file << " not present in " << HITSCAN_SHARED_SCENES_DIR;
  const Mesh mesh = load_ply(*path).mesh();
  const auto boxes = triangle_boxes(mesh);
  const SahParams p{1, 4, 16, 0};
  const Bvh2 median = build_median_tree(mesh, 4, 0);
  const Bvh2 sweep = build_sweep_tree(boxes, p);
  const Bvh2 binned = build_binned_tree(boxes, p);
  for (const Bvh2* t : {&sweep, &binned}) {
    EXPECT_EQ(t->validate(mesh.triangle_count(), boxes), "");
    expect_sah_well_formed(*t, p, mesh.triangle_count());
  }
  EXPECT_TRUE(same_tree(binned, build_binned_tree(boxes, {1, 4, 16, 1})));
  const double cm = sah_cost(median, {}), cs = sah_cost(sweep, {}), cb = sah_cost(binned, {});
  std::printf("[ SAH      ] %s: median %.4f sweep %.4f binned %.4f | sweep/median %.4f "
              "binned/sweep %.4f\n",
              file.c_str(), cm, cs, cb, cs / cm, cb / cs);
  ::testing::Test::RecordProperty("sweep_over_median", std::to_string(cs / cm));
  ::testing::Test::RecordProperty("binned_over_sweep", std::to_string(cb / cs));
  EXPECT_LE(cs, cm);
  EXPECT_LE(cb, 1.05 * cs);
  EXPECT_GE(cb, 0.95 * cs);
}

TEST(SahQuality, SharedSceneBunny) { check_sah_quality("bunny.ply"); }
TEST(SahQuality, SharedSceneSibenik) { check_sah_quality("sibenik.ply"); }
TEST(SahQuality, SharedSceneCrytekSponza) { check_sah_quality("crytek_sponza.ply"); }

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
