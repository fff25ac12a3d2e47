// The geometric kernels on hand-made cases: the watertight triangle test (hits, misses, edges,
// vertices, parallel and in-plane rays, the open interval, degenerate triangles, barycentrics,
// direction scaling), the slab test, and watertightness of closed meshes through every
// registered structure.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "expect_hits.hpp"
#include "geometry/aabb.hpp"
#include "geometry/triangle.hpp"
#include "hitscan/accel.hpp"
#include "scenes.hpp"

namespace hitscan::test {
namespace {

std::optional<TriangleHit> hit(const Triangle& tri, Vec3f org, Vec3f dir, float tmin = 0.0f,
                               float tmax = inf) {
  TriangleHit h{};
  if (!intersect_triangle(WatertightRay::make(org, dir), tri, tmin, tmax, h)) return std::nullopt;
  return h;
}

const Triangle unit_tri{{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};

TEST(Triangle, HitsCentreWithBarycentrics) {
  const auto h = hit(unit_tri, {0.25f, 0.25f, 1.0f}, {0, 0, -1});
  ASSERT_TRUE(h);
  EXPECT_FLOAT_EQ(h->t, 1.0f);
  // p = (1 - u - v) p0 + u p1 + v p2 = (u, v, 0)
  EXPECT_FLOAT_EQ(h->u, 0.25f);
  EXPECT_FLOAT_EQ(h->v, 0.25f);

  const auto g = hit(unit_tri, {0.1f, 0.6f, 2.0f}, {0, 0, -1});
  ASSERT_TRUE(g);
  EXPECT_FLOAT_EQ(g->t, 2.0f);
  EXPECT_NEAR(g->u, 0.1f, 1e-6f);
  EXPECT_NEAR(g->v, 0.6f, 1e-6f);
}

TEST(Triangle, IsTwoSided) {
  const auto above = hit(unit_tri, {0.2f, 0.3f, 1.0f}, {0, 0, -1});
  const auto below = hit(unit_tri, {0.2f, 0.3f, -1.0f}, {0, 0, 1});
  ASSERT_TRUE(above);
  ASSERT_TRUE(below);
  EXPECT_FLOAT_EQ(above->t, below->t);
  EXPECT_FLOAT_EQ(above->u, below->u);
  EXPECT_FLOAT_EQ(above->v, below->v);
}

TEST(Triangle, BarycentricsOfAGeneralTriangle) {
  const Triangle tri{{0.3f, -0.2f, 0.5f}, {1.7f, 0.4f, -0.3f}, {-0.4f, 1.1f, 0.9f}};
  Rng rng(7);
  for (int i = 0; i < 200; ++i) {
    float u = rng.uniform(0.01f, 0.98f), v = rng.uniform(0.01f, 0.98f);
    if (u + v > 0.99f) u = 0.99f - u * 0.5f, v = (0.99f - u) * 0.5f;
    const Vec3f p = tri.p0 * (1.0f - u - v) + tri.p1 * u + tri.p2 * v;
    const Vec3f o = p + rng.unit_vector() * 3.0f;
    const auto h = hit(tri, o, p - o);
    ASSERT_TRUE(h) << "i = " << i;
    EXPECT_NEAR(h->t, 1.0f, 1e-5f);
    EXPECT_NEAR(h->u, u, 1e-5f);
    EXPECT_NEAR(h->v, v, 1e-5f);
  }
}

TEST(Triangle, MissesOutside) {
  EXPECT_FALSE(hit(unit_tri, {0.75f, 0.75f, 1.0f}, {0, 0, -1}));
  EXPECT_FALSE(hit(unit_tri, {-0.1f, 0.5f, 1.0f}, {0, 0, -1}));
  EXPECT_FALSE(hit(unit_tri, {0.5f, -1e-6f, 1.0f}, {0, 0, -1}));
  EXPECT_FALSE(hit(unit_tri, {0.25f, 0.25f, 1.0f}, {0, 0, 1}));  // pointing away
  EXPECT_FALSE(hit(unit_tri, {0.25f, 0.25f, 1.0f}, {5, 5, -1}));  // oblique, lands outside
}

TEST(Triangle, HitsExactlyOnEdgesAndVertices) {
  // The watertight test treats the boundary as inside (edge function exactly 0).
  for (Vec3f p : {Vec3f{0.5f, 0, 0}, Vec3f{0, 0.5f, 0}, Vec3f{0.5f, 0.5f, 0}, Vec3f{0.25f, 0.75f, 0},
                  Vec3f{0, 0, 0}, Vec3f{1, 0, 0}, Vec3f{0, 1, 0}}) {
    SCOPED_TRACE(testing::Message() << "target (" << p.x << ", " << p.y << ")");
    const auto h = hit(unit_tri, p + Vec3f{0, 0, 1}, {0, 0, -1});
    ASSERT_TRUE(h);
    EXPECT_EQ(h->t, 1.0f);
    EXPECT_FLOAT_EQ(h->u, p.x);
    EXPECT_FLOAT_EQ(h->v, p.y);
    // Also obliquely, exactly through the same point (o + 1 * d = p in exact arithmetic).
    const Vec3f o = p + Vec3f{0.5f, -0.25f, 1.0f};
    EXPECT_TRUE(hit(unit_tri, o, p - o));
  }
}

TEST(Triangle, SharedEdgeOfTwoTrianglesIsNotAGap) {
  // A quad split along its diagonal; rays through points of the diagonal from many directions
  // must hit at least one of the two triangles.
  const Triangle a{{0, 0, 0}, {1, 0, 0}, {1, 1, 0}}, b{{0, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  Rng rng(3);
  for (int i = 0; i < 500; ++i) {
    const float s = float(rng.below(1024)) / 1024.0f;
    const Vec3f p{s, s, 0};
    Vec3f d = rng.unit_vector();
    if (d.z == 0.0f) continue;
    if (d.z > 0) d = d * -1.0f;
    const Vec3f o = p - d * 2.0f;
    EXPECT_TRUE(hit(a, o, d) || hit(b, o, d)) << "diagonal point " << s;
  }
}

TEST(Triangle, ParallelAndInPlaneRaysMiss) {
  EXPECT_FALSE(hit(unit_tri, {0.25f, 0.25f, 1.0f}, {1, 0, 0}));   // parallel, above
  EXPECT_FALSE(hit(unit_tri, {-1.0f, 0.25f, 0.0f}, {1, 0, 0}));   // in the plane, across it
  EXPECT_FALSE(hit(unit_tri, {-1.0f, -1.0f, 0.0f}, {1, 1, 0}));   // in the plane, diagonal
  EXPECT_FALSE(hit(unit_tri, {0.2f, 0.2f, 0.0f}, {1, 2, 0}));     // in the plane, from inside
}

TEST(Triangle, OpenIntervalBoundaries) {
  const Vec3f o{0.25f, 0.25f, 1.0f}, d{0, 0, -1};
  const auto base = hit(unit_tri, o, d);
  ASSERT_TRUE(base);
  const float t = base->t;
  ASSERT_EQ(t, 1.0f);
  EXPECT_FALSE(hit(unit_tri, o, d, 0.0f, t));  // tmax == t: excluded
  EXPECT_TRUE(hit(unit_tri, o, d, 0.0f, std::nextafter(t, 2.0f)));
  EXPECT_FALSE(hit(unit_tri, o, d, t, inf));   // tmin == t: excluded
  EXPECT_TRUE(hit(unit_tri, o, d, std::nextafter(t, 0.0f), inf));
  EXPECT_FALSE(hit(unit_tri, o, d, t, t));
  EXPECT_FALSE(hit(unit_tri, o, d, 2.0f, 0.5f));  // empty interval
  // A ray starting on the triangle: t = 0 is outside (0, inf).
  EXPECT_FALSE(hit(unit_tri, {0.25f, 0.25f, 0.0f}, {0.1f, 0.2f, 1.0f}));
}

TEST(Triangle, NonUnitDirectionsScaleT) {
  const Vec3f o{0.3f, 0.1f, 1.5f};
  const Vec3f d{-0.1f, 0.2f, -1.0f};
  const auto h1 = hit(unit_tri, o, d);
  ASSERT_TRUE(h1);
  for (float k : {2.0f, 0.5f, 8.0f, 0.125f}) {  // powers of two: exact
    const auto hk = hit(unit_tri, o, d * k);
    ASSERT_TRUE(hk);
    EXPECT_EQ(hk->t, h1->t / k) << "k = " << k;
    EXPECT_EQ(hk->u, h1->u);
    EXPECT_EQ(hk->v, h1->v);
  }
  for (float k : {3.0f, 0.3f, 1000.0f, 1e-3f}) {
    const auto hk = hit(unit_tri, o, d * k);
    ASSERT_TRUE(hk);
    EXPECT_NEAR(hk->t * k, h1->t, 1e-5f * h1->t) << "k = " << k;
    EXPECT_NEAR(hk->u, h1->u, 1e-6f);
    EXPECT_NEAR(hk->v, h1->v, 1e-6f);
  }
}

TEST(Triangle, NanCodedDegenerateNeverHits) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const Triangle degenerate{{nan, nan, nan}, {nan, nan, nan}, {nan, nan, nan}};
  EXPECT_FALSE(hit(degenerate, {0, 0, 1}, {0, 0, -1}));
  EXPECT_FALSE(hit(degenerate, {0.1f, 0.2f, 0.3f}, {1, 1, 1}));
}

// Zero-area triangles, as a mesh: flagged, NaN-coded, and never reported by any structure, even
// for rays aimed exactly at their points.
TEST(Triangle, DegenerateTrianglesAreKeptAndNeverHit) {
  Scene s;
  s.name = "degenerates";
  s.add_triangle({0, 0, 0}, {1, 1, 1}, {2, 2, 2});           // collinear, distinct
  s.add_triangle({0, 0, 0}, {2, 0, 0}, {1, 0, 0});           // collinear, middle vertex last
  s.add_triangle({0.5f, 0, 0}, {0.5f, 0, 0}, {0.5f, 1, 0});  // repeated vertex
  s.add_triangle({3, 3, 3}, {3, 3, 3}, {3, 3, 3});           // a point
  s.add_face(0, 0, 4);                                       // repeated index
  s.add_triangle({10, 0, 0}, {11, 0, 0}, {10, 1, 0});        // one real triangle, id 5
  const Mesh mesh = s.mesh();
  ASSERT_EQ(mesh.triangle_count(), 6u);
  EXPECT_EQ(mesh.degenerate_count(), 5u);
  for (std::size_t f = 0; f < 5; ++f) EXPECT_TRUE(mesh.is_degenerate(f)) << f;
  EXPECT_FALSE(mesh.is_degenerate(5));
  const auto tris = make_triangles(mesh);
  for (std::size_t f = 0; f < 5; ++f) EXPECT_TRUE(std::isnan(tris[f].p0.x)) << f;

  Rays rays;
  for (Vec3f p : {Vec3f{0.5f, 0.5f, 0.5f}, Vec3f{1, 1, 1}, Vec3f{0, 0, 0}, Vec3f{1.5f, 0, 0},
                  Vec3f{0.5f, 0.5f, 0}, Vec3f{0.5f, 0, 0}, Vec3f{3, 3, 3}, Vec3f{1, 0, 0}}) {
    for (Vec3f d : {Vec3f{0, 0, -1}, Vec3f{1, -1, 0.5f}, Vec3f{-0.25f, 1, -1}, Vec3f{1, 0, 0}})
      rays.add(p - d * 2.0f, d);
  }
  rays.add({10.25f, 0.25f, 1}, {0, 0, -1});  // the real triangle
  for (const std::string& name : structures()) {
    SCOPED_TRACE(name);
    const Accel accel = Accel::build(s.mesh(), {name, 1, 2});
    const Hits h = intersect(accel, rays.view());
    for (std::size_t i = 0; i + 1 < rays.size(); ++i)
      EXPECT_EQ(h.prim[i], invalid_prim) << describe_ray(rays.view(), i);
    EXPECT_EQ(h.prim.back(), 5);
    const auto occ = occluded(accel, rays.view());
    for (std::size_t i = 0; i + 1 < rays.size(); ++i) EXPECT_EQ(occ[i], 0) << i;
    EXPECT_EQ(occ.back(), 1);
  }
}

// ---- Slab test ----------------------------------------------------------------------------

bool box_hit(const Aabb& b, Vec3f o, Vec3f d, float tmin = 0.0f, float tmax = inf,
             float* t_near_out = nullptr) {
  float t_near = -1;
  const bool r = intersect_box(BoxRay::make(o, d), b, tmin, tmax, t_near);
  if (t_near_out) *t_near_out = t_near;
  return r;
}

const Aabb unit_box{{0, 0, 0}, {1, 1, 1}};

TEST(Slab, HitsAndEntryDistance) {
  float t = 0;
  EXPECT_TRUE(box_hit(unit_box, {-1, 0.5f, 0.5f}, {1, 0, 0}, 0, inf, &t));
  EXPECT_EQ(t, 1.0f);
  EXPECT_TRUE(box_hit(unit_box, {-1, -1, -1}, {1, 1, 1}, 0, inf, &t));
  EXPECT_EQ(t, 1.0f);
  EXPECT_TRUE(box_hit(unit_box, {0.5f, 0.5f, 0.5f}, {0.3f, -0.2f, 0.1f}, 0, inf, &t));  // inside
  EXPECT_EQ(t, 0.0f);  // clamped to tmin
  EXPECT_TRUE(box_hit(unit_box, {3, 0.5f, 0.5f}, {-2, 0, 0}, 0, inf, &t));  // non-unit direction
  EXPECT_EQ(t, 1.0f);
}

TEST(Slab, AxisAlignedRaysWithZeroComponents) {
  for (float zero : {0.0f, -0.0f}) {
    SCOPED_TRACE(std::signbit(zero) ? "-0" : "+0");
    EXPECT_TRUE(box_hit(unit_box, {-1, 0.5f, 0.5f}, {1, zero, zero}));
    EXPECT_TRUE(box_hit(unit_box, {0.5f, 2, 0.5f}, {zero, -1, zero}));
    EXPECT_TRUE(box_hit(unit_box, {0.5f, 0.5f, -3}, {zero, zero, 0.5f}));
    EXPECT_FALSE(box_hit(unit_box, {-1, 1.5f, 0.5f}, {1, zero, zero}));   // above the box
    EXPECT_FALSE(box_hit(unit_box, {-1, -0.5f, 0.5f}, {1, zero, zero}));  // below the box
    EXPECT_FALSE(box_hit(unit_box, {-1, 0.5f, 0.5f}, {-1, zero, zero}));  // pointing away
  }
}

TEST(Slab, OriginOnABoxFace) {
  // Rays lying in a face plane of the (closed) box cross it; a zero direction component whose
  // origin coordinate equals the box bound must count as inside that slab, on either side.
  for (float zero : {0.0f, -0.0f}) {
    SCOPED_TRACE(std::signbit(zero) ? "-0" : "+0");
    EXPECT_TRUE(box_hit(unit_box, {-1, 1, 0.5f}, {1, zero, zero}));  // in the y = hi face
    EXPECT_TRUE(box_hit(unit_box, {-1, 0, 0.5f}, {1, zero, zero}));  // in the y = lo face
    EXPECT_TRUE(box_hit(unit_box, {-1, 1, 1}, {1, zero, zero}));     // along the edge y = z = 1
    EXPECT_TRUE(box_hit(unit_box, {0, 0, -1}, {zero, zero, 1}));     // along the edge x = y = 0
    EXPECT_TRUE(box_hit(unit_box, {1, 0.5f, 2}, {zero, zero, -1}));  // in the x = hi face
  }
  // Origin on a face, travelling in or out.
  float t = -1;
  EXPECT_TRUE(box_hit(unit_box, {0, 0.5f, 0.5f}, {1, 0, 0}, 0, inf, &t));
  EXPECT_EQ(t, 0.0f);
  EXPECT_TRUE(box_hit(unit_box, {1, 0.5f, 0.5f}, {1, 0.1f, 0}));  // leaving: touches at t = 0
  EXPECT_FALSE(box_hit(unit_box, {1, 0.5f, 0.5f}, {1, 0.1f, 0}, 1e-3f));
  // A flat box (a triangle in z = 0.5): a ray in that plane, and one crossing it.
  const Aabb flat{{0, 0, 0.5f}, {1, 1, 0.5f}};
  EXPECT_TRUE(box_hit(flat, {-1, 0.5f, 0.5f}, {1, 0, 0}));
  EXPECT_TRUE(box_hit(flat, {0.5f, 0.5f, 1}, {0.1f, 0, -1}));
  EXPECT_FALSE(box_hit(flat, {-1, 0.5f, 0.6f}, {1, 0, 0}));
}

TEST(Slab, MissesAndInterval) {
  EXPECT_FALSE(box_hit(unit_box, {-1, -1, 0.5f}, {1, 0.1f, 0}));   // passes below
  EXPECT_FALSE(box_hit(unit_box, {2, 0.5f, 0.5f}, {1, 0, 0}));     // behind the origin
  EXPECT_FALSE(box_hit(unit_box, {-2, 3, 0.5f}, {1, -0.5f, 0}));   // passes the corner
  EXPECT_FALSE(box_hit(unit_box, {-1, 0.5f, 0.5f}, {1, 0, 0}, 0, 0.5f));  // tmax before entry
  EXPECT_FALSE(box_hit(unit_box, {-1, 0.5f, 0.5f}, {1, 0, 0}, 2.5f));     // tmin after exit
  EXPECT_TRUE(box_hit(unit_box, {-1, 0.5f, 0.5f}, {1, 0, 0}, 1.5f, 1.75f));
}

// ---- Through every structure ------------------------------------------------------------------

// A ray along a leaf box's max face, through a vertex of its triangle (exactly the boundary
// case of the slab test): the triangle is hit by the triangle test, so every structure must
// report it.
TEST(Geometry, RayAlongBoxFaceThroughVertexIsFound) {
  Scene s;
  s.name = "tilted";
  s.add_triangle({0, 0, 0}, {1, 0, 1}, {0, 1, 1});
  Rays rays;
  for (float zero : {0.0f, -0.0f}) {
    rays.add({1, -1, 1}, {zero, 1, zero});  // in the planes x = 1 and z = 1 (box max faces)
    rays.add({-1, 0, 0}, {1, zero, zero});  // in the planes y = 0 and z = 0 (box min faces)
    rays.add({0, 1, 3}, {zero, zero, -1});  // in x = 0 (min) and y = 1 (max)
  }
  const Accel ref = Accel::build(s.mesh(), {"naive", 1, 4});
  const Hits expected = intersect(ref, rays.view());
  for (std::size_t i = 0; i < rays.size(); ++i)
    ASSERT_EQ(expected.prim[i], 0) << describe_ray(rays.view(), i);
  for (const std::string& name : structures()) {
    SCOPED_TRACE(name);
    const Accel accel = Accel::build(s.mesh(), {name, 1, 4});
    EXPECT_TRUE(hits_match(accel.mesh(), rays.view(), expected, intersect(accel, rays.view())));
  }
}

// Watertightness: rays aimed exactly at every shared edge's midpoint and every vertex of a
// closed mesh, from outside and inside, all hit at the expected t in every structure; as do
// random rays from inside.
class Watertight : public testing::TestWithParam<std::string> {};

TEST_P(Watertight, ClosedMeshesHaveNoHoles) {
  for (const Scene& scene : {closed_sphere(8), closed_sphere(2), closed_cube(8), closed_cube(2)}) {
    SCOPED_TRACE(scene.name + " with " + std::to_string(scene.face_count()) + " triangles");
    std::vector<float> expected_t;
    Rays rays = closed_mesh_feature_rays(scene, 0, &expected_t);
    const std::size_t feature_count = rays.size();
    rays.append(rays_inside(scene, 500, 21));
    for (unsigned leaf : {1u, 4u}) {
      const Accel accel = Accel::build(scene.mesh(), variant_options(GetParam(), 0, leaf));
      const Hits h = intersect(accel, rays.view());
      const auto occ = occluded(accel, rays.view());
      std::size_t misses = 0;
      for (std::size_t i = 0; i < rays.size(); ++i) {
        const bool ok = h.found(i) && occ[i] == 1 &&
                        (i >= feature_count || std::abs(h.t[i] - expected_t[i]) <=
                                                   1e-5f * expected_t[i]);
        if (!ok && ++misses <= 5)
          ADD_FAILURE() << "leaf " << leaf << ": " << describe_ray(rays.view(), i)
                        << (i < feature_count ? " (feature ray)" : " (from inside)") << ": prim "
                        << h.prim[i] << " t " << h.t[i] << " occluded " << int(occ[i])
                        << ", expected a hit"
                        << (i < feature_count ? " at t " + std::to_string(expected_t[i]) : "");
      }
      EXPECT_EQ(misses, 0u) << "of " << rays.size() << " rays (" << feature_count
                            << " aimed at edges and vertices)";
    }
  }
}

INSTANTIATE_TEST_SUITE_P(AllStructures, Watertight, testing::ValuesIn(structure_variants()),
                         structure_test_name);

}  // namespace
}  // namespace hitscan::test
