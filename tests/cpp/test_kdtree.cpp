// kdtree.sah beyond the generic suites (which test every registered structure against naive):
// KdTree::validate() on every generator and on corrupted trees; the build is deterministic
// and within the kernel's depth bound; and against naive on the cases a space subdivision
// gets wrong first: triangles lying exactly in split planes (axis-aligned grids, stacked
// coplanar layers), triangles spanning many cells, rays running inside split planes, rays
// starting inside cells, flat scenes, axis-aligned rays and rays with zero components whose
// origins lie exactly on the tree's split planes.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "builders/kdtree_sah.hpp"
#include "builders/prim_ref.hpp"
#include "expect_hits.hpp"
#include "geometry/triangle.hpp"
#include "hitscan/accel.hpp"
#include "hitscan/error.hpp"
#include "layouts/kdtree.hpp"
#include "scenes.hpp"

namespace hitscan::test {
namespace {

constexpr const char* kd = "kdtree.sah";

KdTree build_tree(const Scene& scene, const KdTreeSahConfig& config = {}) {
  const Mesh mesh = scene.mesh();
  return build_kdtree_sah(make_triangles(mesh), triangle_boxes(mesh), config);
}

BuildOptions kd_options(unsigned threads = 0) {
  BuildOptions o;
  o.structure = kd;
  o.threads = threads;
  return o;
}

/// Closest and any hit of kdtree.sah against naive, with the rays' own intervals and a few
/// scalar ones; the tree must also be valid.
void expect_matches_naive(const Scene& scene, const Rays& rays) {
  SCOPED_TRACE(scene.name);
  const Mesh mesh = scene.mesh();
  EXPECT_EQ(build_tree(scene).validate(make_triangles(mesh)), "");
  const Accel naive = Accel::build(mesh, {"naive"});
  const Accel tree = Accel::build(mesh, kd_options());
  {
    const Hits expected = intersect(naive, rays.view());
    EXPECT_TRUE(hits_match(mesh, rays.view(), expected, intersect(tree, rays.view())));
    EXPECT_TRUE(occluded_match(rays.view(), expected, occluded(tree, rays.view())));
  }
  const std::pair<float, float> intervals[] = {{0.0f, inf}, {0.3f, inf}, {0.0f, 0.7f}};
  for (const auto& [t0, t1] : intervals) {
    SCOPED_TRACE("t in (" + std::to_string(t0) + ", " + std::to_string(t1) + ")");
    const RayBatchView view = rays.view(t0, t1);
    const Hits expected = intersect(naive, view);
    EXPECT_TRUE(hits_match(mesh, view, expected, intersect(tree, view)));
    EXPECT_TRUE(occluded_match(view, expected, occluded(tree, view)));
  }
}

void add_quad(Scene& s, Vec3f a, Vec3f b, Vec3f c, Vec3f d) {
  s.add_triangle(a, b, c);
  s.add_triangle(a, c, d);
}

/// An 8 x 8 grid of unit-eighth quads in z = 0, and a stack of 4 x 4 grids in z = 1/4, 1/2,
/// 3/4 (half of them offset by 1/16): every coordinate exact, so the split planes the SAH
/// picks pass exactly through the triangles' planes and edges.
Scene planar_grid() {
  Scene s;
  s.name = "planar_grid";
  for (int i = 0; i < 8; ++i)
    for (int j = 0; j < 8; ++j) {
      const float x0 = float(i) / 8, x1 = float(i + 1) / 8;
      const float y0 = float(j) / 8, y1 = float(j + 1) / 8;
      add_quad(s, {x0, y0, 0}, {x1, y0, 0}, {x1, y1, 0}, {x0, y1, 0});
    }
  for (int layer = 1; layer <= 3; ++layer) {
    const float z = float(layer) / 4, shift = float(layer % 2) / 16;
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) {
        const float x0 = float(i) / 4 + shift, x1 = x0 + 0.125f;
        const float y0 = float(j) / 4, y1 = y0 + 0.125f;
        add_quad(s, {x0, y0, z}, {x1, y0, z}, {x1, y1, z}, {x0, y1, z});
      }
  }
  // Vertical walls in x = 1/2 and y = 3/8: triangles lying in the other two axes' planes.
  add_quad(s, {0.5f, 0, 0}, {0.5f, 1, 0}, {0.5f, 1, 0.5f}, {0.5f, 0, 0.5f});
  add_quad(s, {0, 0.375f, 0.25f}, {1, 0.375f, 0.25f}, {1, 0.375f, 0.75f}, {0, 0.375f, 0.75f});
  return s;
}

/// The split positions of a tree, per axis.
std::vector<float> split_positions(const KdTree& tree, int axis) {
  std::vector<float> out;
  for (const KdNode& n : tree.nodes)
    if (!n.is_leaf() && n.axis() == axis) out.push_back(n.split());
  return out;
}

/// Rays with a zero direction component on `axis` whose origin lies exactly on one of the
/// tree's split planes along that axis (they run inside the plane), plus rays crossing those
/// planes head-on, from random points of the scene's box.
Rays in_plane_rays(const Scene& scene, const KdTree& tree, std::size_t per_axis,
                   std::uint64_t seed) {
  Rng rng(seed);
  Vec3f lo, hi;
  scene.bounds(lo, hi);
  const Vec3f margin = (hi - lo) * 0.1f;
  lo = lo - margin, hi = hi + margin;
  Rays rays;
  for (int axis = 0; axis < 3; ++axis) {
    std::vector<float> planes = split_positions(tree, axis);
    planes.push_back(lo[axis] + margin[axis]);  // the root box's faces too
    planes.push_back(hi[axis] - margin[axis]);
    for (std::size_t i = 0; i < per_axis; ++i) {
      Vec3f o = rng.in_box(lo, hi);
      const float plane = planes[rng.below(std::uint32_t(planes.size()))];
      float* oc = axis == 0 ? &o.x : axis == 1 ? &o.y : &o.z;
      *oc = plane;
      Vec3f d = rng.unit_vector();
      float* dc = axis == 0 ? &d.x : axis == 1 ? &d.y : &d.z;
      switch (i % 4) {
        case 0: *dc = 0.0f; break;          // inside the plane
        case 1: *dc = -0.0f; break;         // the same with a negative zero
        case 2: d = Vec3f{}, *dc = 1.0f; break;  // head-on, from a point on the plane
        default: {                          // axis-aligned inside the plane
          d = Vec3f{};
          const int other = (axis + 1 + int(i / 4 % 2)) % 3;
          (other == 0 ? d.x : other == 1 ? d.y : d.z) = (i / 8 % 2) ? 1.0f : -1.0f;
        }
      }
      rays.add(o, d);
    }
  }
  return rays;
}

/// Rays aimed head-on (axis-aligned) at the grid's vertices, edges and quad centres.
Rays grid_head_on_rays(int cells) {
  Rays rays;
  for (int i = 0; i <= 2 * cells; ++i)
    for (int j = 0; j <= 2 * cells; ++j) {
      const float x = float(i) / float(2 * cells), y = float(j) / float(2 * cells);
      rays.add({x, y, 2.0f}, {0, 0, -1});
      rays.add({x, y, -1.0f}, {0, 0, 1});
      rays.add({x, 2.0f, 0.5f - y * 0.5f}, {0, -1, 0});
    }
  return rays;
}

Rays standard_rays(const Scene& scene, std::size_t n, std::uint64_t seed) {
  Rays rays = random_rays(scene, n, seed);
  rays.append(primary_rays(scene, 16, 16));
  rays.append(axis_aligned_rays(scene, n / 2, seed + 1));
  rays.append(rays_from_triangles(scene, n / 4, seed + 2));
  rays.append(edge_on_rays(scene, n / 4, seed + 3));
  return rays;
}

/// Random origins strictly inside the scene's box (inside some cell), random directions.
Rays rays_inside_box(const Scene& scene, std::size_t n, std::uint64_t seed) {
  Rng rng(seed);
  Vec3f lo, hi;
  scene.bounds(lo, hi);
  Rays rays;
  for (std::size_t i = 0; i < n; ++i) rays.add(rng.in_box(lo, hi), rng.unit_vector());
  return rays;
}

TEST(KdTreeLayout, ValidOnEveryGenerator) {
  for (const Case& c : generator_cases()) {
    SCOPED_TRACE(c.scene.name);
    const KdTree tree = build_tree(c.scene);
    EXPECT_EQ(tree.validate(make_triangles(c.scene.mesh())), "");
    EXPECT_LE(tree.depth(), kdtree_max_depth);
    for (std::size_t depth : {1u, 2u, 5u}) {
      KdTreeSahConfig config;
      config.max_depth = depth;
      const KdTree shallow = build_tree(c.scene, config);
      EXPECT_EQ(shallow.validate(make_triangles(c.scene.mesh())), "");
      EXPECT_LE(shallow.depth(), depth);
    }
  }
}

TEST(KdTreeLayout, ValidateFails) {
  const Scene scene = random_soup(300, 7);
  const std::vector<Triangle> tris = make_triangles(scene.mesh());
  const KdTree good = build_tree(scene);
  ASSERT_EQ(good.validate(tris), "");
  ASSERT_FALSE(good.nodes[0].is_leaf());
  {
    KdTree t = good;
    t.prim_ids[0] = std::uint32_t(tris.size());
    EXPECT_NE(t.validate(tris), "");
  }
  {
    KdTree t = good;  // a triangle twice in one leaf
    bool done = false;
    for (const KdNode& n : t.nodes)
      if (!done && n.is_leaf() && n.count() >= 2) {
        t.prim_ids[n.first() + 1] = t.prim_ids[n.first()];
        done = true;
      }
    ASSERT_TRUE(done);
    EXPECT_NE(t.validate(tris), "");
  }
  {
    KdTree t = good;  // every leaf emptied: triangles not referenced
    for (KdNode& n : t.nodes)
      if (n.is_leaf()) n = KdNode::leaf(n.first(), 0);
    EXPECT_NE(t.validate(tris), "");
  }
  {
    KdTree t = good;  // the root split outside the root cell
    const int axis = t.nodes[0].axis();
    t.nodes[0] = KdNode::inner(axis, t.bounds.hi[axis] + 1.0f, t.nodes[0].left_child());
    EXPECT_NE(t.validate(tris), "");
  }
  {
    KdTree t = good;  // a child index pointing back at the root
    t.nodes[0] = KdNode::inner(t.nodes[0].axis(), t.nodes[0].split(), 0);
    EXPECT_NE(t.validate(tris), "");
  }
  {
    KdTree t = good;  // a root box that misses part of the scene
    t.bounds.hi.x -= 0.25f;
    EXPECT_NE(t.validate(tris), "");
  }
  {
    KdTree t = good;  // a reference whose triangle lies outside its leaf's cell
    std::uint32_t node = 0;
    Aabb cell = t.bounds;
    std::vector<std::pair<std::uint32_t, Aabb>> stack{{0u, t.bounds}};
    while (!stack.empty()) {  // the first non-empty leaf and its cell
      std::tie(node, cell) = stack.back();
      stack.pop_back();
      if (t.nodes[node].is_leaf()) {
        if (t.nodes[node].count() > 0) break;
        continue;
      }
      Aabb left, right;
      split_cell(cell, t.nodes[node].axis(), t.nodes[node].split(), left, right);
      stack.push_back({t.nodes[node].left_child() + 1, right});
      stack.push_back({t.nodes[node].left_child(), left});
    }
    ASSERT_GT(t.nodes[node].count(), 0u);
    std::uint32_t outside = 0;
    while (outside < tris.size() && !(kd_triangle_box(tris[outside]).lo.x > cell.hi.x ||
                                      kd_triangle_box(tris[outside]).lo.y > cell.hi.y ||
                                      kd_triangle_box(tris[outside]).lo.z > cell.hi.z))
      ++outside;
    ASSERT_LT(outside, tris.size());
    t.prim_ids[t.nodes[node].first()] = outside;
    EXPECT_NE(t.validate(tris), "");
  }
}

TEST(KdTreeLayout, DeterministicAndWithinTheStackOnAdversarialInput) {
  const Scene scene = random_soup(2000, 21);
  const KdTree a = build_tree(scene), b = build_tree(scene);
  ASSERT_EQ(a.nodes.size(), b.nodes.size());
  EXPECT_EQ(a.prim_ids, b.prim_ids);
  for (std::size_t i = 0; i < a.nodes.size(); ++i) {
    EXPECT_EQ(a.nodes[i].word, b.nodes[i].word);
    EXPECT_EQ(a.nodes[i].payload, b.nodes[i].payload);
  }
  // Threads do not change the answers (the build is sequential anyway).
  const Mesh mesh = scene.mesh();
  const Rays rays = random_rays(scene, 500, 3);
  EXPECT_TRUE(identical(intersect(Accel::build(mesh, kd_options(1)), rays.view()),
                        intersect(Accel::build(mesh, kd_options(0)), rays.view())));
  // Many coincident triangles among tiny ones: the SAH would keep cutting, the bound stops it.
  Scene heap = random_soup(500, 22, 0.01f);
  heap.name = "coincident_heap";
  for (int i = 0; i < 400; ++i)
    heap.add_triangle({0.1f, 0.1f, 0.1f}, {0.9f, 0.2f, 0.5f}, {0.4f, 0.9f, 0.8f});
  const KdTree deep = build_tree(heap);
  EXPECT_LE(deep.depth(), kdtree_max_depth);
  EXPECT_EQ(deep.validate(make_triangles(heap.mesh())), "");
  expect_matches_naive(heap, standard_rays(heap, 800, 23));
}

TEST(KdTree, TrianglesLyingInSplitPlanes) {
  const Scene scene = planar_grid();
  const KdTree tree = build_tree(scene);
  Rays rays = standard_rays(scene, 1000, 31);
  rays.append(grid_head_on_rays(8));
  rays.append(in_plane_rays(scene, tree, 600, 32));
  rays.append(rays_inside_box(scene, 500, 33));
  expect_matches_naive(scene, rays);
}

TEST(KdTree, BigTrianglesAmongSmallOnes) {
  Scene scene = random_soup(3000, 41, 0.02f);
  scene.name = "big_among_small";
  Rng rng(42);
  for (int i = 0; i < 12; ++i)
    scene.add_triangle(rng.in_box({-0.5f, -0.5f, -0.5f}, {1.5f, 1.5f, 1.5f}),
                       rng.in_box({-0.5f, -0.5f, -0.5f}, {1.5f, 1.5f, 1.5f}),
                       rng.in_box({-0.5f, -0.5f, -0.5f}, {1.5f, 1.5f, 1.5f}));
  const KdTree tree = build_tree(scene);
  Rays rays = standard_rays(scene, 1500, 43);
  rays.append(in_plane_rays(scene, tree, 400, 44));
  rays.append(rays_inside_box(scene, 800, 45));
  expect_matches_naive(scene, rays);
}

TEST(KdTree, RaysInsideSplitPlanesOfAClosedCube) {
  for (const Scene& scene : {closed_cube(4), closed_sphere(6)}) {
    const KdTree tree = build_tree(scene);
    Rays rays = in_plane_rays(scene, tree, 800, 51);
    rays.append(axis_aligned_rays(scene, 600, 52));
    rays.append(closed_mesh_feature_rays(scene));
    rays.append(rays_inside(scene, 400, 53));
    expect_matches_naive(scene, rays);
  }
}

TEST(KdTree, RaysStartingInsideCells) {
  const Scene scene = random_soup(1500, 61);
  Rays rays = rays_inside_box(scene, 2000, 62);
  rays.append(rays_from_triangles(scene, 1000, 63));
  expect_matches_naive(scene, rays);
}

TEST(KdTree, FlatScenes) {
  // All triangles in z = 0.3 (the root box has no depth), then in x = -2 (another axis).
  for (int axis : {2, 0}) {
    Scene scene;
    scene.name = "flat_axis_" + std::to_string(axis);
    Rng rng(70 + axis);
    const auto point = [&] {
      const float a = rng.uniform(), b = rng.uniform();
      return axis == 2 ? Vec3f{a, b, 0.3f} : Vec3f{-2.0f, a, b};
    };
    for (int i = 0; i < 800; ++i) {
      const Vec3f c = point();
      const Vec3f e1 = (point() - c) * 0.1f, e2 = (point() - c) * 0.1f;
      Vec3f p1 = c + e1, p2 = c + e2;
      (axis == 2 ? p1.z : p1.x) = (axis == 2 ? 0.3f : -2.0f);  // exactly in the plane
      (axis == 2 ? p2.z : p2.x) = (axis == 2 ? 0.3f : -2.0f);
      scene.add_triangle(c, p1, p2);
    }
    const KdTree tree = build_tree(scene);
    EXPECT_GT(tree.nodes.size(), 1u);
    Rays rays = standard_rays(scene, 1000, 73);
    rays.append(in_plane_rays(scene, tree, 600, 74));
    for (int i = 0; i < 300; ++i) {  // perpendicular, head-on
      Vec3f o = point();
      Vec3f d{};
      (axis == 2 ? o.z : o.x) += (i % 2 ? 1.0f : -1.0f);
      (axis == 2 ? d.z : d.x) = (i % 2 ? -1.0f : 1.0f);
      rays.add(o, d);
    }
    expect_matches_naive(scene, rays);
  }
}

TEST(KdTree, ZeroDirectionComponents) {
  const Scene scene = tiny_grid(24, 81);
  const KdTree tree = build_tree(scene);
  Rays rays = axis_aligned_rays(scene, 1500, 82);
  rays.append(in_plane_rays(scene, tree, 900, 83));
  Rng rng(84);
  Vec3f lo, hi;
  scene.bounds(lo, hi);
  for (int i = 0; i < 600; ++i) {  // one zero component, origins anywhere
    Vec3f d = rng.unit_vector();
    (i % 3 == 0 ? d.x : i % 3 == 1 ? d.y : d.z) = 0.0f;
    rays.add(rng.in_box(lo - Vec3f{0.5f, 0.5f, 0.5f}, hi + Vec3f{0.5f, 0.5f, 0.5f}), d);
  }
  expect_matches_naive(scene, rays);
}

TEST(KdTree, SmallAndDegenerateMeshes) {
  Scene one;
  one.name = "one_triangle";
  one.add_triangle({0, 0, 0}, {1, 0, 0}, {0, 1, 0});
  expect_matches_naive(one, standard_rays(one, 400, 91));

  Scene coincident;
  coincident.name = "coincident";
  for (int i = 0; i < 50; ++i) coincident.add_triangle({0, 0, 0}, {1, 0, 0.5f}, {0, 1, 1});
  expect_matches_naive(coincident, standard_rays(coincident, 400, 92));

  Scene degenerate;  // only zero-area triangles: one empty leaf
  degenerate.name = "all_degenerate";
  degenerate.add_triangle({0, 0, 0}, {1, 1, 1}, {2, 2, 2});
  degenerate.add_triangle({0, 1, 0}, {0, 1, 0}, {1, 0, 0});
  const KdTree tree = build_tree(degenerate);
  EXPECT_EQ(tree.validate(make_triangles(degenerate.mesh())), "");
  ASSERT_EQ(tree.nodes.size(), 1u);
  EXPECT_EQ(tree.nodes[0].count(), 0u);
  const Rays rays = random_rays(degenerate, 200, 93);
  const Hits hits = intersect(Accel::build(degenerate.mesh(), kd_options()), rays.view());
  for (std::size_t i = 0; i < rays.size(); ++i) EXPECT_FALSE(hits.found(i));

  // Mixed in: degenerate triangles are left out, the others all found.
  const Scene mixed = with_degenerates(400, 94);
  expect_matches_naive(mixed, standard_rays(mixed, 600, 95));
}

TEST(KdTree, Stats) {
  const Scene scene = random_soup(2000, 101);
  const AccelStats s = Accel::build(scene.mesh(), kd_options()).stats();
  EXPECT_EQ(s.nodes, 2 * s.leaves - 1);
  EXPECT_GE(s.depth, 2u);
  EXPECT_LE(s.depth, kdtree_max_depth);
  EXPECT_TRUE(std::isnan(s.epo));
  EXPECT_GE(s.extra.at("references_per_triangle"), 1.0);
  std::size_t leaves = 0, refs = 0;
  for (std::size_t k = 0; k < s.leaf_size_histogram.size(); ++k)
    leaves += s.leaf_size_histogram[k], refs += k * s.leaf_size_histogram[k];
  EXPECT_EQ(leaves, s.leaves);
  EXPECT_NEAR(double(refs) / 2000.0, s.extra.at("references_per_triangle"), 1e-9);
  EXPECT_GE(s.predicted_nodes_per_ray, 1.0);
  EXPECT_GT(s.predicted_triangles_per_ray, 0.0);
  // With the default costs (1, 1): inner node areas plus the triangle term.
  EXPECT_GT(s.sah_cost, s.predicted_triangles_per_ray);
  EXPECT_LT(s.sah_cost, s.predicted_nodes_per_ray + s.predicted_triangles_per_ray);
  EXPECT_GE(s.average_leaf_depth, 1.0);
  EXPECT_LE(s.average_leaf_depth, double(s.depth));
  EXPECT_GT(s.memory_bytes, 0u);

  // A flat scene has area; a one-triangle scene is a single leaf with prediction 1 x 1.
  Scene one;
  one.add_triangle({0, 0, 0}, {1, 0, 0}, {0, 1, 0});
  const AccelStats t = Accel::build(one.mesh(), kd_options()).stats();
  EXPECT_EQ(t.nodes, 1u);
  EXPECT_DOUBLE_EQ(t.predicted_nodes_per_ray, 1.0);
  EXPECT_DOUBLE_EQ(t.predicted_triangles_per_ray, 1.0);
}

// The build options that apply to a kd-tree reach its builder: the SAH constants (a dearer
// inner node gives fewer nodes, and stats() reports the constants given), min_leaf_size (no
// inner node over that few triangles) and max_leaf_size (splits past the cost model's leaves).
TEST(KdTree, HonoursTheBuildOptions) {
  const Scene scene = random_soup(3000, 103);
  const Mesh mesh = scene.mesh();
  const auto stats_with = [&](auto set) {
    BuildOptions o = kd_options();
    o.max_leaf_size = 65535;  // the cost model alone decides unless set() says otherwise
    set(o);
    return Accel::build(mesh, o).stats();
  };
  const AccelStats cheap = stats_with([](BuildOptions& o) { o.traversal_cost = 0.25f; });
  const AccelStats dear = stats_with([](BuildOptions& o) { o.traversal_cost = 8.0f; });
  EXPECT_LT(dear.nodes, cheap.nodes / 2);
  EXPECT_EQ(dear.traversal_cost, 8.0);
  EXPECT_EQ(cheap.traversal_cost, 0.25);
  const AccelStats scaled = stats_with([](BuildOptions& o) {
    o.traversal_cost = 2.0f, o.intersection_cost = 8.0f;  // the ratio of `cheap`
  });
  EXPECT_EQ(scaled.nodes, cheap.nodes);

  // Forced splits past 2 triangles: more nodes, smaller leaves. Not all leaves get that small:
  // a split only goes on where its best plane leaves each side fewer triangles, and straddling
  // triangles (copied to both sides) make some pairs of children as big as their parent.
  const auto mean_filled_leaf = [](const AccelStats& s) {
    double refs = 0, leaves = 0;
    for (std::size_t k = 1; k < s.leaf_size_histogram.size(); ++k)
      refs += double(k * s.leaf_size_histogram[k]), leaves += double(s.leaf_size_histogram[k]);
    return refs / leaves;
  };
  const AccelStats free = stats_with([](BuildOptions&) {});
  const AccelStats forced = stats_with([](BuildOptions& o) { o.max_leaf_size = 2; });
  EXPECT_GT(forced.nodes, free.nodes);
  EXPECT_LT(mean_filled_leaf(forced), 0.95 * mean_filled_leaf(free));

  // min_leaf_size: every inner node holds more distinct triangles than it.
  KdTreeSahConfig config;
  config.min_leaf_size = 24;
  const KdTree tree = build_tree(scene, config);
  EXPECT_EQ(tree.validate(make_triangles(mesh)), "");
  std::vector<std::vector<std::uint32_t>> below(tree.nodes.size());
  for (std::size_t i = tree.nodes.size(); i-- > 0;) {  // children come after their parent
    const KdNode& n = tree.nodes[i];
    if (n.is_leaf()) {
      const auto first = tree.prim_ids.begin() + n.first();
      below[i].assign(first, first + n.count());
    } else {
      const std::vector<std::uint32_t>& right = below[n.left_child() + 1];
      below[i] = below[n.left_child()];
      below[i].insert(below[i].end(), right.begin(), right.end());
    }
    std::sort(below[i].begin(), below[i].end());
    below[i].erase(std::unique(below[i].begin(), below[i].end()), below[i].end());
    if (!n.is_leaf()) {
      EXPECT_GT(below[i].size(), 24u) << "inner node " << i;
    }
  }
  KdTreeSahConfig small;
  small.min_leaf_size = 1;
  EXPECT_GT(build_tree(scene, small).nodes.size(), tree.nodes.size());
}

// Past the layout's 30-bit indices the build fails with an Error, in release builds too,
// instead of packing truncated indices: checked with a limit lowered to reach it.
TEST(KdTreeLimits, PastTheIndexLimitTheBuildFailsWithAnError) {
  const Scene scene = random_soup(2000, 31);
  KdTreeSahConfig config;
  config.max_indices = 500;
  try {
    (void)build_tree(scene, config);
    ADD_FAILURE() << "a tree past its index limit was built";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::unsupported);
    EXPECT_NE(std::string(e.what()).find("kdtree.sah"), std::string::npos) << e.what();
  }
  config.max_indices = KdNode::max_index;
  EXPECT_NO_THROW((void)build_tree(scene, config));
}

}  // namespace
}  // namespace hitscan::test
