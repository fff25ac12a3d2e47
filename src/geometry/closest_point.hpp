// The point of a triangle closest to a query point, in double precision, with the feature it
// lies on (the triangle's inside, an edge or a vertex): the Voronoi regions of the triangle
// tested vertex, edge, vertex, edge, edge, then the inside (Ericson 2005, section 5.1.5).
#pragma once

#include <cmath>

#include "geometry/macros.hpp"
#include "hitscan/types.hpp"

namespace hitscan {

struct Vec3d {
  double x = 0, y = 0, z = 0;
};
HITSCAN_INLINE Vec3d to_double(Vec3f a) { return {a.x, a.y, a.z}; }
HITSCAN_INLINE Vec3d operator+(Vec3d a, Vec3d b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
HITSCAN_INLINE Vec3d operator-(Vec3d a, Vec3d b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
HITSCAN_INLINE Vec3d operator*(Vec3d a, double s) { return {a.x * s, a.y * s, a.z * s}; }
HITSCAN_INLINE double dot(Vec3d a, Vec3d b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
HITSCAN_INLINE Vec3d cross(Vec3d a, Vec3d b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
HITSCAN_INLINE double length(Vec3d a) { return std::sqrt(dot(a, a)); }

/// Where on its triangle a closest point lies: inside (face), on the edge between corners
/// `a` and `b`, or at corner `a`. Corners are 0, 1, 2 for p0, p1, p2.
struct TriangleFeature {
  enum Kind : unsigned char { face, edge, vertex } kind = face;
  unsigned char a = 0, b = 0;
};

struct ClosestOnTriangle {
  Vec3d point;
  double u = 0, v = 0;      // point = (1 - u - v) p0 + u p1 + v p2
  double distance2 = 0;     // |query - point|^2, computed from point (ties agree bitwise)
  TriangleFeature feature;
};

inline ClosestOnTriangle closest_on_triangle(Vec3d p, Vec3d p0, Vec3d p1, Vec3d p2) {
  ClosestOnTriangle r;
  const auto finish = [&](double u, double v, TriangleFeature f) {
    r.u = u, r.v = v, r.feature = f;
    // The corners themselves where the point is one, so that triangles sharing a vertex
    // report it identically.
    r.point = f.kind == TriangleFeature::vertex ? (f.a == 0 ? p0 : f.a == 1 ? p1 : p2)
                                                : p0 + (p1 - p0) * u + (p2 - p0) * v;
    const Vec3d d = p - r.point;
    r.distance2 = dot(d, d);
    return r;
  };
  using F = TriangleFeature;
  const Vec3d e01 = p1 - p0, e02 = p2 - p0, d0 = p - p0;
  const double s1 = dot(e01, d0), s2 = dot(e02, d0);
  if (s1 <= 0 && s2 <= 0) return finish(0, 0, {F::vertex, 0, 0});
  const Vec3d d1 = p - p1;
  const double s3 = dot(e01, d1), s4 = dot(e02, d1);
  if (s3 >= 0 && s4 <= s3) return finish(1, 0, {F::vertex, 1, 1});
  const double w2 = s1 * s4 - s3 * s2;  // twice the signed area weight of p2
  if (w2 <= 0 && s1 >= 0 && s3 <= 0) return finish(s1 / (s1 - s3), 0, {F::edge, 0, 1});
  const Vec3d d2 = p - p2;
  const double s5 = dot(e01, d2), s6 = dot(e02, d2);
  if (s6 >= 0 && s5 <= s6) return finish(0, 1, {F::vertex, 2, 2});
  const double w1 = s5 * s2 - s1 * s6;
  if (w1 <= 0 && s2 >= 0 && s6 <= 0) return finish(0, s2 / (s2 - s6), {F::edge, 0, 2});
  const double w0 = s3 * s6 - s5 * s4;
  if (w0 <= 0 && s4 - s3 >= 0 && s5 - s6 >= 0) {
    const double t = (s4 - s3) / ((s4 - s3) + (s5 - s6));
    return finish(1 - t, t, {F::edge, 1, 2});
  }
  const double inv = 1.0 / (w0 + w1 + w2);
  return finish(w1 * inv, w2 * inv, {F::face, 0, 0});
}

}  // namespace hitscan
