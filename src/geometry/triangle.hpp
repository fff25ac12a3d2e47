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

/// Per-ray shear constants of the watertight test.
struct WatertightRay {
  Vec3f org;
  int kx, ky, kz;      // permutation putting the dominant direction axis last
  float sx, sy, sz;    // shear and scale mapping the direction to (0, 0, 1)

  static WatertightRay make(Vec3f org, Vec3f dir) {
    const Vec3f a{std::abs(dir.x), std::abs(dir.y), std::abs(dir.z)};
    WatertightRay r;
    r.org = org;
    r.kz = largest_axis(a);
    r.kx = (r.kz + 1) % 3;
    r.ky = (r.kx + 1) % 3;
    if (dir[r.kz] < 0.0f) std::swap(r.kx, r.ky);  // keep the winding, hence the sign of det
    r.sx = dir[r.kx] / dir[r.kz];
    r.sy = dir[r.ky] / dir[r.kz];
    r.sz = 1.0f / dir[r.kz];
    return r;
  }
};

struct TriangleHit {
  float t, u, v;
};

/// True when the ray hits the triangle at tmin < t < tmax; then fills hit.
HITSCAN_INLINE bool intersect_triangle(const WatertightRay& r, const Triangle& tri, float tmin,
                                       float tmax, TriangleHit& hit) {
  const Vec3f a = tri.p0 - r.org, b = tri.p1 - r.org, c = tri.p2 - r.org;
  const float az = a[r.kz], bz = b[r.kz], cz = c[r.kz];
  const float ax = a[r.kx] - r.sx * az, ay = a[r.ky] - r.sy * az;
  const float bx = b[r.kx] - r.sx * bz, by = b[r.ky] - r.sy * bz;
  const float cx = c[r.kx] - r.sx * cz, cy = c[r.ky] - r.sy * cz;

  float u = cx * by - cy * bx;
  float v = ax * cy - ay * cx;
  float w = bx * ay - by * ax;
  // Exactly on an edge in float: decide in double, where the products are exact.
  if (u == 0.0f || v == 0.0f || w == 0.0f) {
    u = static_cast<float>(double(cx) * double(by) - double(cy) * double(bx));
    v = static_cast<float>(double(ax) * double(cy) - double(ay) * double(cx));
    w = static_cast<float>(double(bx) * double(ay) - double(by) * double(ax));
  }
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

}  // namespace hitscan
