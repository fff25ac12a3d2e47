// The counted queries (Accel::intersect_counted / occluded_counted) for every registered
// structure: the same answers as the uncounted kernels, counters that obey what a traversal
// must do (a box test for every node entered, no triangle tested twice, nothing visited by a
// ray that misses the root box, any-hit a prefix of closest-hit), and, for uniformly random
// lines, mean work per ray equal to the SAH prediction of stats() (Cauchy-Crofton: a random
// line that meets a convex body K meets a convex body inside it, C, with probability
// area(C) / area(K)).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "expect_hits.hpp"
#include "hitscan/accel.hpp"
#include "scenes.hpp"

namespace hitscan::test {
namespace {

constexpr std::uint32_t poison = 0xdeadbeefu;

struct Counts {
  std::vector<std::uint32_t> nodes, boxes, tris;
  explicit Counts(std::size_t n) : nodes(n, poison), boxes(n, poison), tris(n, poison) {}
  CounterBatchView view() { return {nodes.data(), boxes.data(), tris.data()}; }
  bool operator==(const Counts&) const = default;
};

struct Counted {
  Hits hits;
  Counts counts;
};

Counted intersect_counted(const Accel& accel, const RayBatchView& rays, QueryOptions o = {}) {
  Counted c{Hits(rays.count), Counts(rays.count)};
  accel.intersect_counted(rays, c.hits.view(), c.counts.view(), o);
  return c;
}

std::vector<std::uint8_t> occluded_counted(const Accel& accel, const RayBatchView& rays,
                                           Counts& counts, QueryOptions o = {}) {
  std::vector<std::uint8_t> out(rays.count, 7);
  accel.occluded_counted(rays, out.data(), counts.view(), o);
  return out;
}

// Does the segment o + t d, t in [t0, t1], meet the box grown (margin > 0) or shrunk
// (margin < 0) by |margin| on every side? In double, for classifying test rays with a safety
// margin either way.
bool segment_meets_box(Vec3f o, Vec3f d, double t0, double t1, Vec3f lo, Vec3f hi,
                       double margin) {
  for (int a = 0; a < 3; ++a) {
    const double l = double(lo[a]) - margin, h = double(hi[a]) + margin;
    if (l > h) return false;
    if (d[a] == 0.0f) {
      if (o[a] < l || o[a] > h) return false;
      continue;
    }
    double n = (l - o[a]) / d[a], f = (h - o[a]) / d[a];
    if (n > f) std::swap(n, f);
    t0 = std::max(t0, n), t1 = std::min(t1, f);
  }
  return t0 <= t1;
}

class Counters : public testing::TestWithParam<std::string> {
 protected:
  Accel build(const Mesh& mesh, std::uint32_t leaf = 4) const {
    return Accel::build(mesh, variant_options(GetParam(), 0, leaf));
  }
};

const std::vector<Case>& cases() {
  static const std::vector<Case> c = generator_cases();
  return c;
}

TEST_P(Counters, SameAnswersAsTheUncountedQueries) {
  for (const Case& c : cases()) {
    SCOPED_TRACE(c.scene.name);
    const Mesh mesh = c.scene.mesh();
    for (std::uint32_t leaf : {4u, 1u}) {
      SCOPED_TRACE("max_leaf_size " + std::to_string(leaf));
      const Accel accel = build(mesh, leaf);
      if (leaf == 1 && accel.stats().nodes == 0) break;  // no tree: the leaf size means nothing
      const float t0 = 0.0f, t1 = inf;
      std::vector<RayBatchView> views{c.rays.view()};
      if (accel.stats().nodes > 0) views.push_back(c.rays.view(t0, t1));  // naive: slow, once
      for (const RayBatchView& rays : views) {
        const Counted counted = intersect_counted(accel, rays);
        EXPECT_TRUE(identical(intersect(accel, rays), counted.hits));
        Counts occ_counts(rays.count);
        EXPECT_EQ(occluded(accel, rays), occluded_counted(accel, rays, occ_counts));
        // Every counter written, for every ray.
        for (const Counts* k : {&counted.counts, static_cast<const Counts*>(&occ_counts)}) {
          std::size_t unwritten = 0;
          for (std::size_t i = 0; i < rays.count; ++i)
            unwritten += k->nodes[i] == poison || k->boxes[i] == poison || k->tris[i] == poison;
          EXPECT_EQ(unwritten, 0u);
        }
        // Per-ray counts do not depend on how the batch is spread over threads.
        EXPECT_TRUE(intersect_counted(accel, rays, {1}).counts == counted.counts);
      }
    }
  }
}

TEST_P(Counters, AnySubsetOfCountersMayBeAsked) {
  const Case& c = cases().front();
  const Accel accel = build(c.scene.mesh());
  const RayBatchView rays = c.rays.view();
  const Counted all = intersect_counted(accel, rays);
  std::vector<std::uint32_t> tris(rays.count, poison), nodes(rays.count, poison);
  Hits h(rays.count);
  accel.intersect_counted(rays, h.view(), {nullptr, nullptr, tris.data()});
  EXPECT_EQ(tris, all.counts.tris);
  accel.intersect_counted(rays, h.view(), {nodes.data(), nullptr, nullptr});
  EXPECT_EQ(nodes, all.counts.nodes);
  accel.intersect_counted(rays, h.view(), {});  // none: just the hits
  EXPECT_TRUE(identical(h, all.hits));
}

TEST_P(Counters, WorkObeysTheTraversalRules) {
  for (const Case& c : cases()) {
    SCOPED_TRACE(c.scene.name);
    const Mesh mesh = c.scene.mesh();
    const std::size_t n = mesh.triangle_count();
    const Accel accel = build(mesh);
    const AccelStats stats = accel.stats();
    const bool has_tree = stats.nodes > 0;
    // Each leaf is entered at most once per ray, so a ray tests at most the tree's triangle
    // references (the triangles, but for SBVH's split references); the kd-tree and the octree
    // mailbox theirs: each triangle at most once.
    std::size_t references = 0;
    for (std::size_t k = 0; k < stats.leaf_size_histogram.size(); ++k)
      references += k * stats.leaf_size_histogram[k];
    const std::string structure = variant_options(GetParam()).structure;
    const bool mailboxed = structure.rfind("kdtree", 0) == 0 || structure == "octree";
    const std::size_t max_tris = mailboxed ? n : std::max(n, references);
    const RayBatchView rays = c.rays.view();
    const Counted closest = intersect_counted(accel, rays);
    Counts any(rays.count);
    const auto blocked = occluded_counted(accel, rays, any);
    std::size_t bad_boxes = 0, bad_tris = 0, bad_naive = 0, bad_prefix = 0, bad_hit = 0;
    for (std::size_t i = 0; i < rays.count; ++i) {
      for (const Counts* k : {&closest.counts, static_cast<const Counts*>(&any)}) {
        bad_boxes += k->boxes[i] < k->nodes[i];  // a node is entered after its box test
        bad_tris += has_tree && k->tris[i] > max_tris;
      }
      // Naive tests every triangle for a closest hit, and has no nodes.
      if (GetParam() == "naive")
        bad_naive += closest.counts.tris[i] != n || closest.counts.nodes[i] != 0 ||
                     closest.counts.boxes[i] != 0;
      // Any hit follows the closest-hit traversal up to its first hit, then stops. (Not so
      // in a batch: once some rays stop, the others' cells are split differently; nor where
      // any hit visits children unsorted.)
      bad_prefix += !traces_batches(GetParam()) && !any_hit_unsorted(GetParam()) &&
                    (any.nodes[i] > closest.counts.nodes[i] ||
                     any.boxes[i] > closest.counts.boxes[i] || any.tris[i] > closest.counts.tris[i]);
      // A hit needs a triangle test, and for a tree the leaf holding it.
      if (closest.hits.found(i))
        bad_hit += closest.counts.tris[i] == 0 || (has_tree && closest.counts.nodes[i] == 0) ||
                   blocked[i] != 1 || any.tris[i] == 0;
    }
    // And it does stop: where rays cross several triangles (the dense soup), any hit does
    // strictly less work in total.
    if (c.scene.name == "random_soup" && n > 1000) {
      std::uint64_t any_total = 0, closest_total = 0;
      for (std::size_t i = 0; i < rays.count; ++i)
        any_total += any.tris[i], closest_total += closest.counts.tris[i];
      EXPECT_LT(any_total, closest_total) << "occluded() does not stop at its first hit";
    }
    EXPECT_EQ(bad_boxes, 0u) << "rays with boxes_tested < nodes_visited";
    EXPECT_EQ(bad_tris, 0u) << "rays testing more triangles than the tree references";
    EXPECT_EQ(bad_naive, 0u) << "naive rays not testing every triangle once";
    EXPECT_EQ(bad_prefix, 0u) << "rays doing more work for occluded() than for intersect()";
    EXPECT_EQ(bad_hit, 0u) << "hits without the work that finds them";
  }
}

// Rays that certainly enter the root box visit it; rays that certainly miss it (pointing away,
// stopping short, or with an empty interval) visit nothing and test no triangle.
TEST_P(Counters, RootBoxEnteredOrMissed) {
  for (const Case& c : cases()) {
    SCOPED_TRACE(c.scene.name);
    const Mesh mesh = c.scene.mesh();
    const Accel accel = build(mesh);
    const bool has_tree = accel.stats().nodes > 0;
    const Vec3f lo = mesh.bounds_min(), hi = mesh.bounds_max(), size = hi - lo;
    const float span = std::max({size.x, size.y, size.z});
    Rng rng(500);
    Rays enter, miss;
    for (int i = 0; i < 400; ++i) {
      // From outside, aimed at a point of the box's inner 80% (flat boxes: their plane).
      const Vec3f target = rng.in_box(lo + size * 0.1f, hi - size * 0.1f);
      const Vec3f dir = rng.unit_vector();
      const Vec3f org = target - dir * (2.0f * span + 1.0f);
      enter.add(org, dir * rng.uniform(0.5f, 2.0f));
      // Pointing away: from beyond a corner, every direction component away from the box.
      const Vec3f away{std::abs(dir.x) + 0.01f, std::abs(dir.y) + 0.01f, std::abs(dir.z) + 0.01f};
      const bool low = i % 2 == 0;
      const Vec3f corner = low ? lo - Vec3f{0.1f, 0.1f, 0.1f} * (span + 1.0f)
                               : hi + Vec3f{0.1f, 0.1f, 0.1f} * (span + 1.0f);
      miss.add(corner, low ? away * -1.0f : away);
      // Aimed at the box but stopping well short of it (the box is within sqrt(3) span of
      // the target, the origin 2 span + 1 from it).
      miss.add(org, dir, 0.0f, 0.2f * span + 0.5f);
      // An empty interval (tmin > tmax), from inside the box.
      miss.add(target, dir, 2.0f, 1.0f);
    }
    for (std::size_t i = 0; i < miss.size(); ++i)
      ASSERT_FALSE(segment_meets_box(miss.origin(i), miss.direction(i), miss.tmin[i],
                                     miss.tmax[i], lo, hi, 1e-3 * (span + 1.0f)) &&
                   miss.tmin[i] < miss.tmax[i])
          << "test ray " << i << " is not a clear miss";
    const Counted in = intersect_counted(accel, enter.view());
    Counts in_any(enter.size());
    occluded_counted(accel, enter.view(), in_any);
    for (std::size_t i = 0; i < enter.size(); ++i) {
      if (has_tree) {
        ASSERT_GE(in.counts.nodes[i], 1u) << describe_ray(enter.view(), i);
        ASSERT_GE(in_any.nodes[i], 1u) << describe_ray(enter.view(), i);
      }
    }
    const Counted out = intersect_counted(accel, miss.view());
    Counts out_any(miss.size());
    const auto blocked = occluded_counted(accel, miss.view(), out_any);
    for (std::size_t i = 0; i < miss.size(); ++i) {
      SCOPED_TRACE(describe_ray(miss.view(), i));
      ASSERT_FALSE(out.hits.found(i));
      ASSERT_EQ(blocked[i], 0);
      ASSERT_EQ(out.counts.nodes[i], 0u);
      ASSERT_EQ(out_any.nodes[i], 0u);
      if (has_tree) {
        ASSERT_EQ(out.counts.tris[i], 0u);
        ASSERT_EQ(out_any.tris[i], 0u);
        ASSERT_LE(out.counts.boxes[i], 1u) << "only the root box may be tested";
      }
    }
  }
}

TEST_P(Counters, PredictionsArePositive) {
  for (const Case& c : cases()) {
    SCOPED_TRACE(c.scene.name);
    const AccelStats s = build(c.scene.mesh()).stats();
    if (std::isnan(s.predicted_triangles_per_ray)) {  // no stored tree to predict from
      EXPECT_TRUE(traces_batches(GetParam()));
      EXPECT_TRUE(std::isnan(s.predicted_nodes_per_ray));
      continue;
    }
    EXPECT_GT(s.predicted_triangles_per_ray, 0.0);
    EXPECT_TRUE(std::isfinite(s.predicted_triangles_per_ray));
    if (s.nodes > 0) {
      // The root alone is one node per ray; leaves hold at most every triangle.
      EXPECT_GE(s.predicted_nodes_per_ray, 1.0);
      EXPECT_LE(s.predicted_nodes_per_ray, double(s.nodes));
      EXPECT_LE(s.predicted_triangles_per_ray, double(s.triangles) * (1 + 1e-6));
    } else {
      EXPECT_EQ(s.predicted_nodes_per_ray, 0.0) << "no nodes to visit";
      EXPECT_EQ(s.predicted_triangles_per_ray, double(s.triangles));
    }
  }
}

// Uniformly distributed lines: a direction uniform on the sphere, and a point uniform on the
// disc through the centre of the box's bounding sphere, perpendicular to it, of the sphere's
// radius (the isotropic measure on lines, restricted to those meeting the sphere). The origin
// sits on the line well outside the sphere, so (0, inf) covers the whole chord; lines that
// miss the root box are dropped. Without hits nothing cuts a traversal short, so a ray visits
// exactly the nodes whose boxes its line meets, and the mean over lines is
// sum area(node) / area(root) = predicted_nodes_per_ray (likewise triangles tested, weighted
// by leaf counts). Tiny triangles make hits, hence early exits, rare.
TEST_P(Counters, MeanWorkOfRandomLinesMatchesThePrediction) {
  const Scene scene = random_soup(3000, 600, 0.01f);
  const Mesh mesh = scene.mesh();
  for (std::uint32_t leaf : {1u, 4u, 16u}) {
    SCOPED_TRACE("max_leaf_size " + std::to_string(leaf));
    const Accel accel = build(mesh, leaf);
    const AccelStats s = accel.stats();
    if (std::isnan(s.predicted_nodes_per_ray)) GTEST_SKIP() << "no stored tree, no prediction";
    const Vec3f lo = mesh.bounds_min(), hi = mesh.bounds_max();
    const Vec3f centre = (lo + hi) * 0.5f, ext = hi - lo;
    const float radius = 0.5f * std::sqrt(dot(ext, ext)) * 1.01f;
    Rng rng(601 + leaf);
    Rays rays;
    // Naive's figure is exact (every triangle) but for the few hits: fewer rays suffice.
    const std::size_t wanted = s.nodes == 0 ? 2000 : 20000;
    while (rays.size() < wanted) {
      const Vec3f d = rng.unit_vector();
      const Vec3f helper = std::abs(d.x) < 0.9f ? Vec3f{1, 0, 0} : Vec3f{0, 1, 0};
      Vec3f u = cross(d, helper);
      u = u * (1.0f / std::sqrt(dot(u, u)));
      const Vec3f v = cross(d, u);
      const float r = radius * std::sqrt(rng.uniform()), phi = 6.28318530718f * rng.uniform();
      const Vec3f p = centre + u * (r * std::cos(phi)) + v * (r * std::sin(phi));
      const Vec3f o = p - d * (3.0f * radius);
      if (segment_meets_box(o, d, 0.0, std::numeric_limits<double>::infinity(), lo, hi, 0.0))
        rays.add(o, d);
    }
    Counts counts(rays.size());
    const auto blocked = occluded_counted(accel, rays.view(), counts);
    double nodes = 0, tris = 0;
    std::size_t hits = 0;
    for (std::size_t i = 0; i < rays.size(); ++i) {
      hits += blocked[i];
      nodes += counts.nodes[i];
      tris += counts.tris[i];
    }
    // The rays that hit stop early, so the means can only be biased low, and only by the
    // work those few rays skip. (Dropping them instead would bias the triangle count far
    // more: a ray that tests a tiny triangle is likely to hit it.)
    ASSERT_LT(hits, rays.size() / 20) << "the triangles should be too small to hit often";
    nodes /= double(rays.size()), tris /= double(rays.size());
    if (s.nodes == 0) {  // naive: no nodes, every triangle but for the rays that hit
      EXPECT_EQ(nodes, 0.0);
      EXPECT_NEAR(tris / s.predicted_triangles_per_ray, 1.0, 0.15);
      break;  // the leaf size means nothing
    }
    const double node_ratio = nodes / s.predicted_nodes_per_ray;
    const double tri_ratio = tris / s.predicted_triangles_per_ray;
    std::printf("[ LINES    ] %s max_leaf_size %u: %zu lines (%zu hit), nodes %.3f / predicted %.3f = %.4f, "
                "triangles %.3f / predicted %.3f = %.4f\n",
                GetParam().c_str(), leaf, rays.size(), hits, nodes, s.predicted_nodes_per_ray, node_ratio, tris,
                s.predicted_triangles_per_ray, tri_ratio);
    EXPECT_NEAR(node_ratio, 1.0, 0.15);
    EXPECT_NEAR(tri_ratio, 1.0, 0.15);
  }
}

INSTANTIATE_TEST_SUITE_P(AllStructures, Counters, testing::ValuesIn(structure_variants()),
                         structure_test_name);

}  // namespace
}  // namespace hitscan::test
