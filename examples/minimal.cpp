// The smallest complete use of hitscan from C++: a unit quad made of two triangles, three
// rays, closest hits printed. Built and run by ctest (example_minimal).
#include <cstdint>
#include <cstdio>

#include "hitscan/hitscan.hpp"

int main() {
  // The quad [0, 1] x [0, 1] in the plane z = 0: 4 vertices, 2 triangles.
  const float vertices[] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0};
  const std::int32_t faces[] = {0, 1, 2, 0, 2, 3};
  const hitscan::Accel accel =
      hitscan::Accel::build(hitscan::Mesh::from_arrays(vertices, 4, faces, 2));

  // Three rays pointing down from z = 1: one into each triangle, one past the quad.
  const float origins[] = {0.75f, 0.25f, 1, 0.25f, 0.75f, 1, 2, 2, 1};
  const float directions[] = {0, 0, -1, 0, 0, -1, 0, 0, -1};
  const float tmin = 0, tmax = 1e30f;  // scalars broadcast to every ray (stride 0)
  const hitscan::RayBatchView rays{origins, directions, &tmin, 0, &tmax, 0, 3};

  float t[3], u[3], v[3];
  std::int32_t prim[3];
  accel.intersect(rays, {t, prim, u, v});
  for (int i = 0; i < 3; ++i) {
    if (prim[i] == hitscan::invalid_prim)
      std::printf("ray %d: miss\n", i);
    else
      std::printf("ray %d: triangle %d at t = %g (u = %g, v = %g)\n", i, prim[i], t[i], u[i], v[i]);
  }
  // A real check, so that ctest fails if the library misbehaves.
  return (prim[0] == 0 && prim[1] == 1 && prim[2] == hitscan::invalid_prim && t[0] == 1.0f) ? 0 : 1;
}
