// Closest points, signed distances and topology: the closest point of one triangle checked by
// its optimality condition, the BVH search against a loop over every triangle (bitwise, ties
// to the lowest id) for points anywhere and exactly on vertices, edges and faces, max_distance,
// and the pseudo-normal sign on closed meshes (welded or not, faces in or out), open meshes
// refused.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "geometry/closest_point.hpp"
#include "geometry/vec.hpp"
#include "hitscan/accel.hpp"
#include "hitscan/error.hpp"
#include "query/winding_number.hpp"
#include "scenes.hpp"

namespace hitscan::test {
namespace {

struct Closest {
  std::vector<float> point, u, v, distance;
  std::vector<std::int32_t> prim;
  explicit Closest(std::size_t n) : point(3 * n, -1), u(n, -1), v(n, -1), distance(n, -1), prim(n, -2) {}
  ClosestPointBatchView view() { return {point.data(), prim.data(), u.data(), v.data(), distance.data()}; }
};

Closest closest_points(const Accel& accel, const std::vector<float>& points,
                       float max_distance = std::numeric_limits<float>::infinity()) {
  Closest c(points.size() / 3);
  accel.closest_points(points.data(), points.size() / 3, max_distance, c.view());
  return c;
}

/// The loop over every non-degenerate triangle, in the same arithmetic.
Closest brute_force(const Scene& scene, const std::vector<float>& points) {
  const Mesh mesh = scene.mesh();
  Closest c(points.size() / 3);
  for (std::size_t i = 0; i < points.size() / 3; ++i) {
    const Vec3d p{points[3 * i], points[3 * i + 1], points[3 * i + 2]};
    double best = std::numeric_limits<double>::infinity();
    for (std::size_t f = 0; f < scene.face_count(); ++f) {
      if (mesh.is_degenerate(f)) continue;
      const ClosestOnTriangle r = closest_on_triangle(
          p, to_double(scene.corner(f, 0)), to_double(scene.corner(f, 1)), to_double(scene.corner(f, 2)));
      if (r.distance2 < best) {
        best = r.distance2;
        c.prim[i] = std::int32_t(f);
        c.point[3 * i] = float(r.point.x), c.point[3 * i + 1] = float(r.point.y);
        c.point[3 * i + 2] = float(r.point.z);
        c.u[i] = float(r.u), c.v[i] = float(r.v), c.distance[i] = float(std::sqrt(r.distance2));
      }
    }
  }
  return c;
}

/// Random points around the scene, and every vertex, edge midpoint and face centroid.
std::vector<float> query_points(const Scene& scene, std::size_t random, std::uint64_t seed) {
  Vec3f lo, hi;
  scene.bounds(lo, hi);
  const Vec3f pad = (hi - lo) * 0.5f;
  Rng rng(seed);
  std::vector<float> pts;
  const auto add = [&](Vec3f p) { pts.insert(pts.end(), {p.x, p.y, p.z}); };
  for (std::size_t i = 0; i < random; ++i) add(rng.in_box(lo - pad, hi + pad));
  for (std::size_t f = 0; f < std::min<std::size_t>(scene.face_count(), 300); ++f) {
    const Vec3f a = scene.corner(f, 0), b = scene.corner(f, 1), c = scene.corner(f, 2);
    add(a), add((a + b) * 0.5f), add((a + b + c) * (1.0f / 3.0f));
  }
  return pts;
}

TEST(ClosestOnTriangle, IsTheProjection) {
  Rng rng(11);
  for (int n = 0; n < 20000; ++n) {
    const Vec3d p0 = to_double(rng.in_box({-1, -1, -1}, {1, 1, 1}));
    const Vec3d p1 = to_double(rng.in_box({-1, -1, -1}, {1, 1, 1}));
    const Vec3d p2 = to_double(rng.in_box({-1, -1, -1}, {1, 1, 1}));
    const Vec3d p = to_double(rng.in_box({-3, -3, -3}, {3, 3, 3}));
    const ClosestOnTriangle r = closest_on_triangle(p, p0, p1, p2);
    ASSERT_GE(r.u, -1e-12);
    ASSERT_GE(r.v, -1e-12);
    ASSERT_LE(r.u + r.v, 1 + 1e-12);
    const Vec3d q = p0 + (p1 - p0) * r.u + (p2 - p0) * r.v;
    ASSERT_LT(length(q - r.point), 1e-12);
    // q is the projection onto the (convex) triangle: no corner lies beyond the plane through
    // q normal to p - q.
    for (const Vec3d& x : {p0, p1, p2}) ASSERT_LE(dot(p - q, x - q), 1e-12) << "case " << n;
    ASSERT_EQ(r.distance2, dot(p - r.point, p - r.point));
  }
}

TEST(ClosestPoints, MatchBruteForce) {
  std::vector<Scene> scenes = {random_soup(400, 1), tiny_grid(12, 2), slivers(200, 3),
                               coplanar(150, 4), closed_sphere(6), closed_cube(5),
                               with_degenerates(200, 5)};
  for (const Scene& scene : scenes) {
    SCOPED_TRACE(scene.name);
    const std::vector<float> pts = query_points(scene, 800, 9);
    const Closest expected = brute_force(scene, pts);
    for (const char* structure : {"naive", "bvh8", "dacrt"}) {
      const Accel accel = Accel::build(scene.mesh(), {structure});
      const Closest got = closest_points(accel, pts);
      for (std::size_t i = 0; i < pts.size() / 3; ++i) {
        ASSERT_EQ(got.prim[i], expected.prim[i]) << "point " << i;
        ASSERT_EQ(got.distance[i], expected.distance[i]) << "point " << i;
        ASSERT_EQ(got.u[i], expected.u[i]) << "point " << i;
        ASSERT_EQ(got.v[i], expected.v[i]) << "point " << i;
        for (int k = 0; k < 3; ++k) ASSERT_EQ(got.point[3 * i + k], expected.point[3 * i + k]);
      }
    }
  }
}

TEST(ClosestPoints, PointsOnTheSurfaceAreAtDistanceZero) {
  const Scene scene = closed_sphere(5);
  std::vector<float> pts;
  for (std::size_t i = 0; i < scene.vertex_count(); ++i) {
    const Vec3f p = scene.vertex(i);
    pts.insert(pts.end(), {p.x, p.y, p.z});
  }
  const Accel accel = Accel::build(scene.mesh(), {"bvh8"});
  const Closest got = closest_points(accel, pts);
  for (std::size_t i = 0; i < scene.vertex_count(); ++i) ASSERT_EQ(got.distance[i], 0.0f);
}

TEST(ClosestPoints, MaxDistance) {
  const Scene scene = random_soup(300, 6);
  const std::vector<float> pts = query_points(scene, 500, 7);
  const Accel accel = Accel::build(scene.mesh(), {"bvh8"});
  const Closest all = closest_points(accel, pts);
  const float reach = 0.05f;
  const Closest near = closest_points(accel, pts, reach);
  std::size_t within = 0;
  for (std::size_t i = 0; i < pts.size() / 3; ++i) {
    if (all.distance[i] <= reach) {
      ++within;
      ASSERT_EQ(near.prim[i], all.prim[i]);
      ASSERT_EQ(near.distance[i], all.distance[i]);
    } else {
      ASSERT_EQ(near.prim[i], invalid_prim);
      ASSERT_EQ(near.distance[i], std::numeric_limits<float>::infinity());
      ASSERT_TRUE(std::isnan(near.point[3 * i]));
    }
  }
  EXPECT_GT(within, 100u);
  EXPECT_LT(within, pts.size() / 3);
  std::vector<float> bad = {0, 0, std::nanf("")};
  EXPECT_THROW(closest_points(accel, bad), Error);
  EXPECT_THROW(closest_points(accel, pts, -1.0f), Error);
}

/// The same surface as separate triangles (no shared indices), optionally turned inside out.
Scene unwelded(const Scene& s, bool flip) {
  Scene out;
  out.name = s.name + (flip ? " unwelded flipped" : " unwelded");
  for (std::size_t f = 0; f < s.face_count(); ++f)
    flip ? out.add_triangle(s.corner(f, 0), s.corner(f, 2), s.corner(f, 1))
         : out.add_triangle(s.corner(f, 0), s.corner(f, 1), s.corner(f, 2));
  return out;
}

TEST(SignedDistance, SideOfClosedMeshesAtEdgesAndVertices) {
  for (const Scene& base : {closed_cube(4), closed_sphere(6)}) {
    for (const Scene& scene : {base, unwelded(base, false), unwelded(base, true)}) {
      SCOPED_TRACE(scene.name);
      const Accel accel = Accel::build(scene.mesh(), {"bvh8"});
      const MeshTopology t = accel.topology();
      ASSERT_TRUE(t.closed()) << t.boundary_edges << " " << t.non_manifold_edges << " "
                              << t.misoriented_edges;
      EXPECT_NE(t.volume, 0.0);
      // Just inside and just outside every vertex and edge midpoint, along the ray from the
      // centre (the surfaces are star-shaped around it), and deep inside and far outside.
      std::vector<float> pts;
      std::vector<int> expected;
      const auto add = [&](Vec3f p, int side) {
        pts.insert(pts.end(), {p.x, p.y, p.z});
        expected.push_back(side);
      };
      for (std::size_t f = 0; f < base.face_count(); ++f)
        for (int k = 0; k < 3; ++k) {
          const Vec3f a = base.corner(f, k), b = base.corner(f, (k + 1) % 3);
          for (const Vec3f& m : {a, (a + b) * 0.5f}) {
            add(m * 0.999f, -1), add(m * 1.001f, 1);
          }
        }
      Rng rng(5);
      for (int i = 0; i < 200; ++i) add(rng.unit_vector() * rng.uniform(0, 0.5f), -1);
      for (int i = 0; i < 200; ++i) add(rng.unit_vector() * rng.uniform(2, 4), 1);
      std::vector<float> sd(expected.size());
      accel.signed_distance(pts.data(), expected.size(), sd.data());
      const Closest c = closest_points(accel, pts);
      for (std::size_t i = 0; i < expected.size(); ++i) {
        ASSERT_EQ(sd[i] > 0 ? 1 : -1, expected[i]) << "point " << i;
        ASSERT_EQ(std::abs(sd[i]), c.distance[i]) << "point " << i;
      }
    }
  }
}

/// The closed mesh without every `step`-th face: holes, boundary edges, no inside.
Scene with_holes(const Scene& closed, std::size_t step) {
  Scene open;
  open.name = closed.name + " with holes";
  for (std::size_t f = 0; f < closed.face_count(); ++f)
    if (f % step != 0)
      open.add_triangle(closed.corner(f, 0), closed.corner(f, 1), closed.corner(f, 2));
  return open;
}

/// The exact sum of every triangle's solid angle, over 4 pi.
std::vector<double> exact_winding_numbers(const Scene& scene, const std::vector<float>& pts) {
  const Mesh mesh = scene.mesh();
  std::vector<double> w(pts.size() / 3, 0.0);
  for (std::size_t i = 0; i < w.size(); ++i) {
    const Vec3d p{pts[3 * i], pts[3 * i + 1], pts[3 * i + 2]};
    for (std::size_t f = 0; f < scene.face_count(); ++f)
      if (!mesh.is_degenerate(f))
        w[i] += solid_angle(to_double(scene.corner(f, 0)) - p, to_double(scene.corner(f, 1)) - p,
                            to_double(scene.corner(f, 2)) - p);
    w[i] /= 4 * 3.14159265358979323846;
  }
  return w;
}

TEST(SolidAngle, OfACubeFaceFromTheCentre) {
  // Half of a face of the cube [-1, 1]^3 covers a twelfth of the sphere around its centre.
  const Vec3d a{-1, -1, 1}, b{1, -1, 1}, c{1, 1, 1};
  EXPECT_NEAR(solid_angle(a, b, c), 4 * 3.14159265358979323846 / 12, 1e-14);
  EXPECT_NEAR(solid_angle(a, c, b), -4 * 3.14159265358979323846 / 12, 1e-14);
  EXPECT_EQ(solid_angle(a, b, a + b), 0.0);  // the viewpoint lies in the triangle's plane
  EXPECT_EQ(solid_angle({0, 0, 0}, b, c), 0.0);  // or at a corner
}

TEST(WindingNumber, ConvergesToTheExactSum) {
  for (const Scene& scene : {random_soup(3000, 11), with_holes(closed_sphere(12), 7),
                             with_degenerates(500, 3), closed_cube(6)}) {
    SCOPED_TRACE(scene.name);
    const std::vector<float> pts = query_points(scene, 400, 9);
    const std::size_t n = pts.size() / 3;
    const std::vector<double> exact = exact_winding_numbers(scene, pts);
    const Accel accel = Accel::build(scene.mesh(), {"bvh8"});
    // beta = inf: every triangle exactly, the sum itself; then the expansion's error, which
    // falls as beta^-3 (a first-order expansion gives 0.01 at beta = 4 on these scenes).
    for (const auto& [beta, tolerance] : {std::pair{std::numeric_limits<float>::infinity(), 1e-6},
                                         std::pair{2.0f, 1e-2}, std::pair{4.0f, 5e-4}}) {
      std::vector<float> w(n);
      accel.winding_number(pts.data(), n, w.data(), beta);
      double worst = 0;
      for (std::size_t i = 0; i < n; ++i) worst = std::max(worst, std::abs(w[i] - exact[i]));
      EXPECT_LT(worst, tolerance) << "beta " << beta;
    }
  }
}

TEST(WindingNumber, OneInsideZeroOutsideMinusOneInsideOut) {
  const Scene sphere = closed_sphere(8);
  Rng rng(21);
  std::vector<float> pts;
  for (int i = 0; i < 300; ++i) {
    const Vec3f p = rng.unit_vector() * (i % 2 ? rng.uniform(0, 0.9f) : rng.uniform(1.1f, 5));
    pts.insert(pts.end(), {p.x, p.y, p.z});
  }
  for (const bool flip : {false, true}) {
    const Scene scene = unwelded(sphere, flip);
    SCOPED_TRACE(scene.name);
    const Accel accel = Accel::build(scene.mesh(), {"bvh2.binned"});
    std::vector<float> w(pts.size() / 3);
    accel.winding_number(pts.data(), w.size(), w.data());
    for (std::size_t i = 0; i < w.size(); ++i)
      ASSERT_NEAR(w[i], i % 2 ? (flip ? -1.0 : 1.0) : 0.0, 1e-2) << "point " << i;
  }
}

TEST(SignedDistance, OpenMeshesTakeTheSideOfTheWindingNumber) {
  const Scene scene = with_holes(closed_sphere(8), 25);
  const Accel accel = Accel::build(scene.mesh(), {"bvh8"});
  EXPECT_GT(accel.topology().boundary_edges, 0u);
  EXPECT_FALSE(accel.topology().closed());
  Rng rng(4);
  std::vector<float> pts;
  std::vector<int> expected;
  for (int i = 0; i < 400; ++i) {
    const bool inside = i % 2;
    const Vec3f p = rng.unit_vector() * (inside ? rng.uniform(0, 0.8f) : rng.uniform(1.2f, 4));
    pts.insert(pts.end(), {p.x, p.y, p.z});
    expected.push_back(inside ? -1 : 1);
  }
  std::vector<float> sd(expected.size()), w(expected.size());
  accel.signed_distance(pts.data(), sd.size(), sd.data());
  accel.winding_number(pts.data(), w.size(), w.data());
  const Closest c = closest_points(accel, pts);
  for (std::size_t i = 0; i < expected.size(); ++i) {
    ASSERT_EQ(sd[i] > 0 ? 1 : -1, expected[i]) << "point " << i << ", winding number " << w[i];
    ASSERT_EQ(std::abs(sd[i]), c.distance[i]) << "point " << i;
  }
}

TEST(WindingNumber, RefusesNonFinitePointsAndBadBeta) {
  const Accel accel = Accel::build(closed_cube(2).mesh(), {"bvh8"});
  const float bad[3] = {0, std::numeric_limits<float>::infinity(), 0};
  float out = 7;
  EXPECT_THROW(accel.winding_number(bad, 1, &out), Error);
  const float good[3] = {0, 0, 0};
  EXPECT_THROW(accel.winding_number(good, 1, &out, 0.0f), Error);
  EXPECT_THROW(accel.winding_number(good, 1, &out, std::nanf("")), Error);
  EXPECT_EQ(out, 7);
}

}  // namespace
}  // namespace hitscan::test
