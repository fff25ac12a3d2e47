// Watertight ray/triangle intersection (Woop, Benthin and Wald 2013, JCGT 2(1)).
// The ray is sheared so that it starts at the origin and points along +z; the three 2D edge
// functions U, V, W are then evaluated in single precision and recomputed in double when one
// is exactly zero, so a ray through a shared edge or vertex of a closed mesh always hits at
// least one of the triangles sharing it. The test is two-sided (no backface culling).
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <utility>
#include <vector>

#include "geometry/vec.hpp"
#include "hitscan/mesh.hpp"

namespace hitscan {

/// Triangle in the form the kernels read. Degenerate triangles are stored with NaN vertices:
/// every comparison on them is false, so every kernel rejects them with no extra branch.
struct Triangle {
  Vec3f p0, p1, p2;
};

inline std::vector<Triangle> make_triangles(const Mesh& mesh) {
  std::vector<Triangle> tris(mesh.triangle_count());
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const auto verts = mesh.vertices();
  const auto faces = mesh.faces();
  for (std::size_t i = 0; i < tris.size(); ++i) {
    tris[i] = mesh.is_degenerate(i)
                  ? Triangle{{nan, nan, nan}, {nan, nan, nan}, {nan, nan, nan}}
                  : Triangle{verts[faces[i][0]], verts[faces[i][1]], verts[faces[i][2]]};
  }
  return tris;
}

/// Per-ray shear constants of the watertight test. The paper swaps kx and ky when d[kz] < 0 to
/// keep the winding for backface culling; this test is two-sided, and the swap would only
/// negate U, V, W and det exactly, leaving t, u and v bitwise the same, so it is dropped. That
/// makes the permutation depend on kz alone, a template parameter of the kernels below.
struct WatertightRay {
  Vec3f org;
  int kz;              // dominant axis of the direction; kx = kz + 1, ky = kz + 2 (mod 3)
  float sx, sy, sz;    // shear and scale mapping the direction to (0, 0, 1)

  HITSCAN_INLINE static WatertightRay make(Vec3f org, Vec3f dir) {
    WatertightRay r;
    r.org = org;
    r.kz = largest_axis({std::abs(dir.x), std::abs(dir.y), std::abs(dir.z)});
    const int kx = (r.kz + 1) % 3, ky = (r.kz + 2) % 3;
    r.sx = dir[kx] / dir[r.kz];
    r.sy = dir[ky] / dir[r.kz];
    r.sz = 1.0f / dir[r.kz];
    return r;
  }
};

/// Calls f.template operator()<KZ>() with the ray's dominant axis as a constant, so that a
/// whole kernel is instantiated per axis and the per-triangle code selects no components.
template <typename F>
HITSCAN_INLINE decltype(auto) with_dominant_axis(const WatertightRay& r, F&& f) {
  switch (r.kz) {
    case 0: return f.template operator()<0>();
    case 1: return f.template operator()<1>();
    default: return f.template operator()<2>();
  }
}

struct TriangleHit {
  float t, u, v;
};

/// The triangle seen from the sheared ray: the depths of its vertices along the dominant axis
/// and the three edge functions (the unnormalised weights of p0, p1, p2), recomputed in double
/// when one is exactly zero in float. A weight that stays exactly zero puts the crossing on
/// the edge opposite that vertex (query/all_hits.cpp reads them so).
struct ShearedTriangle {
  float az, bz, cz;
  float u, v, w;
};

template <int KZ>
HITSCAN_INLINE ShearedTriangle shear_triangle(const WatertightRay& r, const Triangle& tri) {
  constexpr int KX = (KZ + 1) % 3, KY = (KZ + 2) % 3;
  const Vec3f a = tri.p0 - r.org, b = tri.p1 - r.org, c = tri.p2 - r.org;
  const float az = a[KZ], bz = b[KZ], cz = c[KZ];
  const float ax = a[KX] - r.sx * az, ay = a[KY] - r.sy * az;
  const float bx = b[KX] - r.sx * bz, by = b[KY] - r.sy * bz;
  const float cx = c[KX] - r.sx * cz, cy = c[KY] - r.sy * cz;

  float u = cx * by - cy * bx;
  float v = ax * cy - ay * cx;
  float w = bx * ay - by * ax;
  // Exactly on an edge in float: decide in double, where the products are exact.
  if (u == 0.0f || v == 0.0f || w == 0.0f) [[unlikely]] {
    u = static_cast<float>(double(cx) * double(by) - double(cy) * double(bx));
    v = static_cast<float>(double(ax) * double(cy) - double(ay) * double(cx));
    w = static_cast<float>(double(bx) * double(ay) - double(by) * double(ax));
  }
  return {az, bz, cz, u, v, w};
}

/// True when the ray hits the triangle at tmin < t < tmax; then fills hit. KZ must be r.kz.
template <int KZ>
HITSCAN_INLINE bool intersect_triangle(const WatertightRay& r, const Triangle& tri, float tmin,
                                       float tmax, TriangleHit& hit) {
  const auto [az, bz, cz, u, v, w] = shear_triangle<KZ>(r, tri);
  if ((u < 0.0f || v < 0.0f || w < 0.0f) && (u > 0.0f || v > 0.0f || w > 0.0f)) return false;
  const float det = u + v + w;
  if (det == 0.0f) return false;  // ray parallel to (or in) the triangle's plane

  const float inv_det = 1.0f / det;
  const float t = (u * az + v * bz + w * cz) * r.sz * inv_det;
  if (!(t > tmin && t < tmax)) return false;  // also rejects NaN (degenerate triangles)
  // u, v, w are the weights of p0, p1, p2; report those of p1 and p2.
  hit = {t, v * inv_det, w * inv_det};
  return true;
}

/// The same with the axis chosen at run time (tests and one-off queries).
HITSCAN_INLINE bool intersect_triangle(const WatertightRay& r, const Triangle& tri, float tmin,
                                       float tmax, TriangleHit& hit) {
  return with_dominant_axis(r, [&]<int KZ>() { return intersect_triangle<KZ>(r, tri, tmin, tmax, hit); });
}

}  // namespace hitscan
