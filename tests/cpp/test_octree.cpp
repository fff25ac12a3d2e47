// The octree (structure "octree"): the exact triangle/box overlap test against clipping, the
// layout invariants on every generator (and that validate() fails on broken trees), and
// the traversal against naive where an octree is fragile: triangles lying in cell planes,
// triangles spanning many cells, rays running inside cell planes or starting inside cells,
// flat scenes, axis-aligned rays with zero (and negative zero) components, coincident
// triangles and fans around one vertex.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "builders/octree.hpp"
#include "expect_hits.hpp"
#include "geometry/triangle_box.hpp"
#include "hitscan/error.hpp"
#include "layouts/octree.hpp"
#include "scenes.hpp"

namespace hitscan::test {
namespace {

// Vec3f's operator[] only reads.
void set(Vec3f& v, int axis, float value) { (axis == 0 ? v.x : axis == 1 ? v.y : v.z) = value; }

// ---- Triangle/box overlap ------------------------------------------------------------------

struct P3 {
  double v[3];
};

// Brute force: clip the triangle by the six half-spaces of the box (Sutherland-Hodgman, in
// double); they overlap when anything is left.
bool clipped_nonempty(const Triangle& t, const double lo[3], const double hi[3]) {
  std::vector<P3> poly = {{{t.p0.x, t.p0.y, t.p0.z}}, {{t.p1.x, t.p1.y, t.p1.z}},
                          {{t.p2.x, t.p2.y, t.p2.z}}};
  for (int a = 0; a < 3; ++a) {
    for (int side = 0; side < 2; ++side) {
      // Signed distance inside >= 0.
      auto dist = [&](const P3& p) { return side == 0 ? p.v[a] - lo[a] : hi[a] - p.v[a]; };
      std::vector<P3> out;
      for (std::size_t i = 0; i < poly.size(); ++i) {
        const P3 &p = poly[i], &q = poly[(i + 1) % poly.size()];
        const double dp = dist(p), dq = dist(q);
        if (dp >= 0) out.push_back(p);
        if ((dp >= 0) != (dq >= 0)) {
          const double s = dp / (dp - dq);
          P3 x;
          for (int k = 0; k < 3; ++k) x.v[k] = p.v[k] + s * (q.v[k] - p.v[k]);
          x.v[a] = side == 0 ? lo[a] : hi[a];
          out.push_back(x);
        }
      }
      poly = std::move(out);
      if (poly.empty()) return false;
    }
  }
  return true;
}

Aabb box_of(Vec3f lo, Vec3f hi) { return {lo, hi}; }

TEST(TriangleBox, HandPickedCases) {
  const Aabb unit = box_of({0, 0, 0}, {1, 1, 1});
  // A large triangle through the box with no vertex inside it.
  EXPECT_TRUE(triangle_overlaps_box({{-5, -5, 0.5f}, {5, -5, 0.5f}, {0, 10, 0.5f}}, unit));
  // Crossing a corner region only, vertices all outside, its box covering the whole cube.
  EXPECT_TRUE(triangle_overlaps_box({{-1, 0.5f, 0.5f}, {2, 0.5f, 0.5f}, {0.5f, 0.5f, 3}}, unit));
  // Its plane misses the box although its bounding box contains it (x + y + z = 3.2).
  EXPECT_FALSE(triangle_overlaps_box({{3.2f, 0, 0}, {0, 3.2f, 0}, {0, 0, 3.2f}}, unit));
  // The same plane at x + y + z = 3 touches the corner (1, 1, 1): overlap.
  EXPECT_TRUE(triangle_overlaps_box({{3, 0, 0}, {0, 3, 0}, {0, 0, 3}}, unit));
  // Touching a face from outside with one vertex, and with a whole edge.
  EXPECT_TRUE(triangle_overlaps_box({{1, 0.5f, 0.5f}, {2, 0.5f, 0.5f}, {2, 0.7f, 0.5f}}, unit));
  EXPECT_TRUE(triangle_overlaps_box({{1, 0.2f, 0.5f}, {1, 0.8f, 0.5f}, {3, 0.5f, 0.5f}}, unit));
  // One float step away from touching: no overlap.
  const float beyond = std::nextafter(1.0f, 2.0f);
  EXPECT_FALSE(
      triangle_overlaps_box({{beyond, 0.5f, 0.5f}, {2, 0.5f, 0.5f}, {2, 0.7f, 0.5f}}, unit));
  // Lying in the face plane z = 1: inside the face, overlapping it partly, beside it.
  EXPECT_TRUE(triangle_overlaps_box({{0.2f, 0.2f, 1}, {0.8f, 0.2f, 1}, {0.5f, 0.8f, 1}}, unit));
  EXPECT_TRUE(triangle_overlaps_box({{0.5f, 0.5f, 1}, {3, 0.5f, 1}, {0.5f, 3, 1}}, unit));
  EXPECT_FALSE(triangle_overlaps_box({{1.5f, 0.2f, 1}, {2.5f, 0.2f, 1}, {2, 0.8f, 1}}, unit));
  // In the face plane, beside the face across its diagonal only (x + y > 2.1): only an edge
  // axis separates it.
  EXPECT_FALSE(triangle_overlaps_box({{2.1f, 0, 1}, {0, 2.1f, 1}, {3, 3, 1}}, unit));
  // Edge-axis separation off the face planes: a triangle near the edge x = 1, y = 1,
  // outside the box, inclined so that its box and plane both reach the cube.
  EXPECT_FALSE(triangle_overlaps_box({{1.6f, 0.5f, -1}, {0.5f, 1.6f, -1}, {1.6f, 0.5f, 2}}, unit));
  EXPECT_TRUE(triangle_overlaps_box({{1.4f, 0.5f, -1}, {0.5f, 1.4f, -1}, {1.4f, 0.5f, 2}}, unit));
  // Degenerate-thin slivers: crossing the box, and passing just outside the edge x=1, y=1.
  EXPECT_TRUE(triangle_overlaps_box({{-1, -1, 0.5f}, {2, 2, 0.5f}, {2, 2.0001f, 0.5f}}, unit));
  EXPECT_FALSE(
      triangle_overlaps_box({{1.3f, 0.8f, 0.5f}, {0.8f, 1.3f, 0.5f}, {0.8f, 1.3001f, 0.5f}}, unit));
  // Collinear (a segment) through the box and beside it; NaN-coded triangles never overlap.
  EXPECT_TRUE(triangle_overlaps_box({{-1, 0.5f, 0.5f}, {0.5f, 0.5f, 0.5f}, {2, 0.5f, 0.5f}}, unit));
  EXPECT_FALSE(triangle_overlaps_box({{-1, 1.5f, 0.5f}, {0.5f, 1.5f, 0.5f}, {2, 1.5f, 0.5f}}, unit));
  const float nan = std::numeric_limits<float>::quiet_NaN();
  EXPECT_FALSE(triangle_overlaps_box({{nan, nan, nan}, {nan, nan, nan}, {nan, nan, nan}}, unit));
  // A flat box (zero extent in z): a triangle crossing its plane, and one lying in it.
  const Aabb flat = box_of({0, 0, 0}, {1, 1, 0});
  EXPECT_TRUE(triangle_overlaps_box({{0.5f, 0.5f, -1}, {0.6f, 0.5f, 1}, {0.5f, 0.6f, 1}}, flat));
  EXPECT_TRUE(triangle_overlaps_box({{0.2f, 0.2f, 0}, {0.4f, 0.2f, 0}, {0.2f, 0.4f, 0}}, flat));
  EXPECT_FALSE(triangle_overlaps_box({{0.2f, 0.2f, 0.1f}, {0.4f, 0.2f, 0}, {0.2f, 0.4f, 0.1f}},
                                     box_of({0.5f, 0.5f, 0}, {1, 1, 0})));
}

TEST(TriangleBox, AgreesWithClippingOnRandomCases) {
  Rng rng(7001);
  std::size_t checked = 0, overlapping = 0, separated_with_box_overlap = 0;
  for (int i = 0; i < 200000; ++i) {
    const Vec3f lo = rng.in_box({0, 0, 0}, {1, 1, 1});
    const Vec3f size = rng.in_box({0.05f, 0.05f, 0.05f}, {1, 1, 1});
    const Aabb box{lo, lo + size};
    // Triangles around the box, of sizes from a tenth of it to several times it.
    const Vec3f centre = lo + size * rng.in_box({-0.5f, -0.5f, -0.5f}, {1.5f, 1.5f, 1.5f});
    const float scale = rng.uniform(0.05f, 1.0f);
    Vec3f p[3];
    for (Vec3f& v : p) v = centre + (rng.unit_vector() * scale);
    if (i % 3 == 0) p[2] = p[1] + rng.unit_vector() * 1e-4f;  // thin
    const Triangle t{p[0], p[1], p[2]};
    // Decide by clipping against the box shrunk and grown by a margin: a robust verdict
    // only when both agree.
    const double m = 1e-7;
    double slo[3], shi[3], glo[3], ghi[3];
    for (int a = 0; a < 3; ++a) {
      slo[a] = box.lo[a] + m, shi[a] = box.hi[a] - m;
      glo[a] = box.lo[a] - m, ghi[a] = box.hi[a] + m;
    }
    const bool inner = clipped_nonempty(t, slo, shi), outer = clipped_nonempty(t, glo, ghi);
    if (inner != outer) continue;
    ++checked;
    overlapping += inner;
    Aabb tb;
    for (const Vec3f& v : p) tb.extend(v);
    const bool boxes_meet = box.lo.x <= tb.hi.x && box.lo.y <= tb.hi.y && box.lo.z <= tb.hi.z &&
                            tb.lo.x <= box.hi.x && tb.lo.y <= box.hi.y && tb.lo.z <= box.hi.z;
    if (!inner && boxes_meet) ++separated_with_box_overlap;
    ASSERT_EQ(triangle_overlaps_box(t, box), inner) << "case " << i;
  }
  std::printf("[ SAT      ] %zu robust cases, %zu overlapping, %zu separated with boxes meeting\n",
              checked, overlapping, separated_with_box_overlap);
  EXPECT_GT(checked, 190000u);
  EXPECT_GT(overlapping, 20000u);
  // The cases a box/box test gets wrong, where the plane and edge axes decide.
  EXPECT_GT(separated_with_box_overlap, 5000u);
}

// ---- Layout invariants ---------------------------------------------------------------------

Octree build(const Mesh& mesh, std::uint32_t leaf = 4) {
  OctreeConfig config;
  config.max_leaf_size = leaf;
  return build_octree(make_triangles(mesh), config);
}

TEST(OctreeLayout, ValidOnEveryGenerator) {
  for (const Case& c : generator_cases()) {
    SCOPED_TRACE(c.scene.name);
    const Mesh mesh = c.scene.mesh();
    const std::vector<Triangle> tris = make_triangles(mesh);
    for (std::uint32_t leaf : {1u, 4u, 13u}) {
      const Octree tree = build(mesh, leaf);
      EXPECT_EQ(tree.validate(tris), "") << "max_leaf_size " << leaf;
      EXPECT_LE(tree.depth(), octree_max_depth);
      // The root is a cube holding every triangle.
      const Vec3f e = tree.root.extent();
      EXPECT_NEAR(e.x, e.y, 1e-6f * e.x);
      EXPECT_NEAR(e.y, e.z, 1e-6f * e.x);
    }
  }
}

TEST(OctreeLayout, ValidateCatchesBrokenTrees) {
  const Scene scene = random_soup(300, 77);
  const Mesh mesh = scene.mesh();
  const std::vector<Triangle> tris = make_triangles(mesh);
  const Octree good = build(mesh);
  ASSERT_EQ(good.validate(tris), "");
  ASSERT_GT(good.nodes.size(), 9u);
  auto first_leaf = [](const Octree& t) {
    for (std::size_t i = 0; i < t.nodes.size(); ++i)
      if (t.nodes[i].is_leaf() && t.nodes[i].count() >= 2) return i;
    return std::size_t(0);
  };
  const std::size_t leaf = first_leaf(good);
  ASSERT_GT(leaf, 0u);
  {
    Octree t = good;  // a triangle twice in one leaf
    t.prim_ids[t.nodes[leaf].index + 1] = t.prim_ids[t.nodes[leaf].index];
    EXPECT_NE(t.validate(tris), "");
  }
  {
    Octree t = good;  // a triangle nowhere: every reference to one id replaced by another
    const std::uint32_t gone = t.prim_ids[0];
    for (std::uint32_t& p : t.prim_ids)
      if (p == gone) p = gone == 0 ? 1 : 0;
    EXPECT_NE(t.validate(tris), "");
  }
  {
    Octree t = good;  // a reference to a triangle far from its cell
    const Aabb cell_all = t.root;
    std::uint32_t far_id = 0;
    // Find a triangle overlapping none of the leaf's cell: the one with the largest distance
    // is good enough; check by the exact test through validate().
    for (std::uint32_t id = 0; id < tris.size(); ++id) {
      t.prim_ids[t.nodes[leaf].index] = id;
      if (t.validate(tris) != "") {
        far_id = id;
        break;
      }
    }
    (void)cell_all;
    t.prim_ids[t.nodes[leaf].index] = far_id;
    EXPECT_NE(t.validate(tris), "");
  }
  {
    Octree t = good;  // an id out of range
    t.prim_ids[0] = static_cast<std::uint32_t>(tris.size());
    EXPECT_NE(t.validate(tris), "");
  }
  {
    Octree t = good;  // the root's mask loses a child: its nodes become unreachable
    t.nodes[0].info &= t.nodes[0].info - 1;
    EXPECT_NE(t.validate(tris), "");
  }
  {
    Octree t = good;  // a child index pointing back at the root
    t.nodes[0].index = 0;
    EXPECT_NE(t.validate(tris), "");
  }
  {
    Octree t = good;  // a leaf range past the references
    t.nodes[leaf].index = static_cast<std::uint32_t>(t.prim_ids.size());
    EXPECT_NE(t.validate(tris), "");
  }
  {
    Octree t = good;  // the cells shifted: references no longer overlap their cells
    t.root.lo = t.root.lo + Vec3f{5, 5, 5};
    t.root.hi = t.root.hi + Vec3f{5, 5, 5};
    EXPECT_NE(t.validate(tris), "");
  }
}

TEST(OctreeLayout, DegenerateTrianglesAreDroppedAndAllowed) {
  const Scene scene = with_degenerates(100, 5);
  const Mesh mesh = scene.mesh();
  const std::vector<Triangle> tris = make_triangles(mesh);
  const Octree tree = build(mesh);
  EXPECT_EQ(tree.validate(tris), "");
  for (std::uint32_t id : tree.prim_ids) EXPECT_FALSE(std::isnan(tris[id].p0.x));
  // Only degenerate triangles: one empty leaf, valid, and nothing is ever hit.
  Scene bad;
  bad.add_triangle({0, 0, 0}, {1, 1, 1}, {2, 2, 2});
  bad.add_triangle({0, 0, 0}, {0, 0, 0}, {1, 0, 0});
  const Mesh bad_mesh = bad.mesh();
  const Octree empty = build(bad_mesh);
  EXPECT_EQ(empty.validate(make_triangles(bad_mesh)), "");
  EXPECT_EQ(empty.nodes.size(), 1u);
  EXPECT_TRUE(empty.prim_ids.empty());
}

TEST(OctreeLayout, CoincidentTrianglesAndFansStayBounded) {
  Scene s;
  for (int i = 0; i < 200; ++i) s.add_triangle({0, 0, 0}, {1, 0, 0}, {0, 1, 0});  // coincident
  // A fan of 300 thin triangles around the vertex (2, 2, 2).
  const Vec3f apex{2, 2, 2};
  for (int i = 0; i < 300; ++i) {
    const float a = 6.2831853f * float(i) / 300.0f, b = 6.2831853f * float(i + 1) / 300.0f;
    s.add_triangle(apex, apex + Vec3f{std::cos(a), std::sin(a), 0.3f},
                   apex + Vec3f{std::cos(b), std::sin(b), 0.3f});
  }
  const Mesh mesh = s.mesh();
  for (std::uint32_t leaf : {1u, 4u}) {
    const Octree tree = build(mesh, leaf);
    EXPECT_EQ(tree.validate(make_triangles(mesh)), "");
    EXPECT_LE(tree.depth(), octree_max_depth);
    std::size_t coincident_refs = 0;
    for (std::uint32_t id : tree.prim_ids) coincident_refs += id < 200;
    std::printf("[ BOUNDED  ] leaf %u: %zu references of the 200 coincident triangles, %zu in all\n",
                leaf, coincident_refs, tree.prim_ids.size());
    // Cutting stops where it would only copy references: the coincident triangles are not
    // copied 8 times per level down to the depth limit.
    EXPECT_LE(coincident_refs, 200u * 16u);
  }
}

// ---- Traversal against naive ---------------------------------------------------------------

void expect_matches_naive(const Scene& scene, const Rays& rays) {
  const Mesh mesh = scene.mesh();
  const Hits expected = intersect(Accel::build(mesh, {"naive"}), rays.view());
  for (std::uint32_t leaf : {1u, 4u, 13u}) {
    SCOPED_TRACE("max_leaf_size " + std::to_string(leaf));
    BuildOptions o;
    o.structure = "octree";
    o.max_leaf_size = leaf;
    const Accel accel = Accel::build(mesh, o);
    EXPECT_TRUE(hits_match(mesh, rays.view(), expected, intersect(accel, rays.view())));
    EXPECT_TRUE(occluded_match(rays.view(), expected, occluded(accel, rays.view())));
  }
}

std::size_t hit_count(const Scene& scene, const Rays& rays) {
  const Hits h = intersect(Accel::build(scene.mesh(), {"naive"}), rays.view());
  std::size_t n = 0;
  for (std::size_t i = 0; i < h.size(); ++i) n += h.found(i);
  return n;
}

// The planes the octree cuts at, down to `levels` below the root, along one axis.
std::vector<float> cell_planes(const Octree& tree, int axis, int levels) {
  std::vector<float> planes = {tree.root.lo[axis], tree.root.hi[axis]};
  for (int l = 0; l < levels; ++l) {
    std::vector<float> next;
    for (std::size_t i = 0; i + 1 < planes.size(); ++i)
      next.insert(next.end(), {planes[i], octree_mid(planes[i], planes[i + 1])});
    next.push_back(planes.back());
    planes = next;
  }
  return planes;
}

// A square grid of small right triangles in the plane z = 0 at the middle of the root (two
// triangles at z = +-1 make the bounds symmetric), and one in x = 0.
Scene midplane_grid() {
  Scene s;
  s.name = "midplane_grid";
  const float k = 24;
  for (int i = 0; i < 24; ++i) {
    for (int j = 0; j < 24; ++j) {
      const float x = -1 + 2 * float(i) / k, y = -1 + 2 * float(j) / k, h = 2.0f / k;
      s.add_triangle({x, y, 0}, {x + h, y, 0}, {x, y + h, 0});
      s.add_triangle({0, x, y}, {0, x + h, y}, {0, x, y + h});
    }
  }
  s.add_triangle({-1, -1, -1}, {-0.9f, -1, -1}, {-1, -0.9f, -1});
  s.add_triangle({1, 1, 1}, {0.9f, 1, 1}, {1, 0.9f, 1});
  return s;
}

TEST(OctreeTraversal, TrianglesInCellPlanesAndRaysInsidePlanes) {
  const Scene scene = midplane_grid();
  const Octree tree = build(scene.mesh());
  ASSERT_EQ(octree_mid(tree.root.lo.z, tree.root.hi.z), 0.0f) << "grid not at the midplane";
  Rng rng(9100);
  Rays rays = random_rays(scene, 1500, 9101);
  rays.append(axis_aligned_rays(scene, 600, 9102));
  rays.append(edge_on_rays(scene, 600, 9103));
  // Rays lying in cell planes of every axis (down to 4 levels), in all directions of the
  // plane, some with a zero component, starting outside and inside the scene.
  for (int axis = 0; axis < 3; ++axis) {
    const std::vector<float> planes = cell_planes(tree, axis, 4);
    for (int i = 0; i < 400; ++i) {
      Vec3f o = rng.in_box({-1.5f, -1.5f, -1.5f}, {1.5f, 1.5f, 1.5f});
      Vec3f d = rng.unit_vector();
      set(o, axis, planes[rng.below(std::uint32_t(planes.size()))]);
      set(d, axis, i % 2 ? 0.0f : -0.0f);
      if (i % 5 == 0) set(d, (axis + 1) % 3, 0.0f);
      if (d.x == 0 && d.y == 0 && d.z == 0) continue;
      rays.add(o, d, i % 3 == 0 ? rng.uniform(0.0f, 1.0f) : 0.0f);
    }
  }
  // Rays crossing the grid planes exactly at cell corners (x, y on planes, z = 0 crossed).
  const std::vector<float> px = cell_planes(tree, 0, 4), py = cell_planes(tree, 1, 4);
  for (int i = 0; i < 400; ++i) {
    const Vec3f target{px[rng.below(std::uint32_t(px.size()))], py[rng.below(std::uint32_t(py.size()))], 0};
    const Vec3f d = rng.unit_vector();
    rays.add(target - d * 3.0f, d);
  }
  EXPECT_GT(hit_count(scene, rays), rays.size() / 10);
  expect_matches_naive(scene, rays);
}

TEST(OctreeTraversal, TrianglesSpanningManyCells) {
  Scene s = random_soup(800, 9200, 0.05f);
  s.name = "big_and_small";
  Rng rng(9201);
  for (int i = 0; i < 20; ++i) {
    const Vec3f c = rng.in_box({0, 0, 0}, {1, 1, 1});
    s.add_triangle(c + rng.unit_vector() * 1.5f, c + rng.unit_vector() * 1.5f,
                   c + rng.unit_vector() * 1.5f);
  }
  Rays rays = random_rays(s, 2000, 9202);
  rays.append(primary_rays(s, 24, 24));
  rays.append(axis_aligned_rays(s, 500, 9203));
  rays.append(rays_from_triangles(s, 500, 9204));
  expect_matches_naive(s, rays);
  const Octree tree = build(s.mesh());
  EXPECT_GT(double(tree.prim_ids.size()) / 820.0, 1.1) << "the big ones should be copied";
}

TEST(OctreeTraversal, RaysStartingInsideCells) {
  const Scene s = random_soup(1500, 9300, 0.1f);
  Rng rng(9301);
  Rays rays;
  for (int i = 0; i < 3000; ++i) {
    const Vec3f o = rng.in_box({0, 0, 0}, {1, 1, 1});
    const Vec3f d = rng.unit_vector() * rng.uniform(0.3f, 3.0f);
    const float t0 = i % 4 == 0 ? rng.uniform(0.0f, 0.5f) : 0.0f;
    const float t1 = i % 7 == 0 ? t0 + rng.uniform(0.0f, 0.3f) : inf;
    rays.add(o, d, t0, t1);
  }
  expect_matches_naive(s, rays);
}

TEST(OctreeTraversal, FlatScenes) {
  // Everything in the plane z = 0.3 (the root box has zero extent in z before it is made a
  // cube), and a second flat scene in x = -2 with triangles meeting at shared edges.
  Scene flat = tiny_grid(24, 9400);
  flat.name = "flat";
  for (std::size_t i = 0; i < flat.vertex_count(); ++i) flat.vertices[3 * i + 2] = 0.3f;
  Scene wall;
  wall.name = "wall";
  for (int i = 0; i < 20; ++i)
    for (int j = 0; j < 20; ++j) {
      const std::int32_t a = wall.add_vertex({-2, float(i), float(j)});
      const std::int32_t b = wall.add_vertex({-2, float(i + 1), float(j)});
      const std::int32_t c = wall.add_vertex({-2, float(i), float(j + 1)});
      const std::int32_t d = wall.add_vertex({-2, float(i + 1), float(j + 1)});
      wall.add_face(a, b, c);
      wall.add_face(b, d, c);
    }
  for (const Scene* s : {&flat, &wall}) {
    SCOPED_TRACE(s->name);
    Rays rays = random_rays(*s, 1500, 9401);
    rays.append(axis_aligned_rays(*s, 800, 9402));
    rays.append(primary_rays(*s, 20, 20));
    rays.append(edge_on_rays(*s, 400, 9403));
    rays.append(rays_from_triangles(*s, 400, 9404));
    const Octree tree = build(s->mesh());
    EXPECT_EQ(tree.validate(make_triangles(s->mesh())), "");
    EXPECT_GT(tree.nodes.size(), 1u);
    expect_matches_naive(*s, rays);
  }
}

TEST(OctreeTraversal, AxisAlignedRaysWithZeroComponents) {
  const Scene s = closed_cube(6);  // faces in axis planes, vertices on cell planes
  Rng rng(9500);
  Rays rays = axis_aligned_rays(s, 2000, 9501);
  for (int i = 0; i < 2000; ++i) {
    const int axis = int(rng.below(3));
    Vec3f d{0, 0, 0};
    set(d, axis, rng.below(2) ? rng.uniform(0.2f, 3.0f) : -rng.uniform(0.2f, 3.0f));
    // Negative zeros in the other components must act as zeros.
    if (i % 2) set(d, (axis + 1) % 3, -0.0f);
    // Origins inside and outside, on vertex coordinates (on cell planes) every third ray.
    Vec3f o = rng.in_box({-1.5f, -1.5f, -1.5f}, {1.5f, 1.5f, 1.5f});
    if (i % 3 == 0) {
      const Vec3f v = s.vertex(rng.below(std::uint32_t(s.vertex_count())));
      set(o, (axis + 1) % 3, v[(axis + 1) % 3]);
      set(o, (axis + 2) % 3, v[(axis + 2) % 3]);
    }
    rays.add(o, d);
  }
  // Exactly along the cube's edges and face planes: rays in the planes x = +-1.
  for (int i = 0; i < 300; ++i) {
    const Vec3f d{0, rng.uniform(-1, 1), rng.uniform(-1, 1)};
    rays.add({i % 2 ? 1.0f : -1.0f, rng.uniform(-3, 3), rng.uniform(-3, 3)}, d);
  }
  EXPECT_GT(hit_count(s, rays), rays.size() / 2);
  expect_matches_naive(s, rays);
}

TEST(OctreeTraversal, CoincidentTrianglesAndFans) {
  Scene s;
  s.name = "coincident_and_fan";
  for (int i = 0; i < 50; ++i) s.add_triangle({0, 0, 0}, {1, 0, 0}, {0, 1, 0});
  const Vec3f apex{0.5f, 0.5f, 1};
  for (int i = 0; i < 120; ++i) {
    const float a = 6.2831853f * float(i) / 120.0f, b = 6.2831853f * float(i + 1) / 120.0f;
    s.add_triangle(apex, apex + Vec3f{std::cos(a), std::sin(a), 0.2f} * 0.5f,
                   apex + Vec3f{std::cos(b), std::sin(b), 0.2f} * 0.5f);
  }
  Rays rays = random_rays(s, 2000, 9601);
  rays.append(primary_rays(s, 24, 24));
  rays.append(axis_aligned_rays(s, 500, 9602));
  Rng rng(9603);
  for (int i = 0; i < 300; ++i) {  // aimed at the apex
    const Vec3f d = rng.unit_vector();
    rays.add(apex - d * 2.0f, d);
  }
  expect_matches_naive(s, rays);
}

TEST(OctreeStructure, Stats) {
  const Scene s = random_soup(1500, 9700);
  BuildOptions o;
  o.structure = "octree";
  const AccelStats st = Accel::build(s.mesh(), o).stats();
  EXPECT_GT(st.nodes, st.leaves);
  EXPECT_GT(st.depth, 2u);
  EXPECT_LE(st.depth, octree_max_depth);
  EXPECT_TRUE(std::isnan(st.epo));
  EXPECT_GE(st.extra.at("references_per_triangle"), 1.0);
  std::size_t leaves = 0, refs = 0;
  for (std::size_t k = 0; k < st.leaf_size_histogram.size(); ++k)
    leaves += st.leaf_size_histogram[k], refs += k * st.leaf_size_histogram[k];
  EXPECT_EQ(leaves, st.leaves);
  EXPECT_DOUBLE_EQ(double(refs) / 1500.0, st.extra.at("references_per_triangle"));
  EXPECT_GE(st.predicted_nodes_per_ray, 1.0);
  EXPECT_GT(st.predicted_triangles_per_ray, 0.0);
  EXPECT_GT(st.sah_cost, st.predicted_triangles_per_ray);
  // A single triangle: the root is a leaf; the whole cell is crossed by every ray.
  Scene one;
  one.add_triangle({0, 0, 0}, {1, 0, 0}, {0, 1, 0});
  const AccelStats s1 = Accel::build(one.mesh(), o).stats();
  EXPECT_EQ(s1.nodes, 1u);
  EXPECT_EQ(s1.depth, 1u);
  EXPECT_DOUBLE_EQ(s1.predicted_nodes_per_ray, 1.0);
  EXPECT_DOUBLE_EQ(s1.predicted_triangles_per_ray, 1.0);
}

TEST(OctreeStructure, DeterministicForAnyThreadCount) {
  const Scene s = random_soup(2000, 9800);
  const Mesh mesh = s.mesh();
  const Octree a = build(mesh), b = build(mesh);
  EXPECT_EQ(a.prim_ids, b.prim_ids);
  ASSERT_EQ(a.nodes.size(), b.nodes.size());
  for (std::size_t i = 0; i < a.nodes.size(); ++i) {
    EXPECT_EQ(a.nodes[i].index, b.nodes[i].index);
    EXPECT_EQ(a.nodes[i].info, b.nodes[i].info);
  }
  const Rays rays = random_rays(s, 2000, 9801);
  BuildOptions o;
  o.structure = "octree";
  o.threads = 1;
  const Accel one = Accel::build(mesh, o);
  o.threads = 0;
  const Accel all = Accel::build(mesh, o);
  EXPECT_TRUE(identical(intersect(one, rays.view()), intersect(all, rays.view())));
}

// Past the layout's 32-bit indices the build fails with an Error, in release builds too:
// checked with a limit lowered to reach it.
TEST(OctreeLimits, PastTheIndexLimitTheBuildFailsWithAnError) {
  const Mesh mesh = random_soup(2000, 32).mesh();
  OctreeConfig config;
  config.max_indices = 300;
  try {
    (void)build_octree(make_triangles(mesh), config);
    ADD_FAILURE() << "a tree past its index limit was built";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::unsupported);
    EXPECT_NE(std::string(e.what()).find("octree"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace hitscan::test
