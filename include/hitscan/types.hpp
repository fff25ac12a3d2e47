// Plain value types shared by the whole public API: points, ray batches and hit batches.
// Batches are views over caller-owned arrays (no copies), in the layout numpy uses for (N, 3).
#pragma once

#include <cstddef>
#include <cstdint>

namespace hitscan {

struct Vec3f {
  float x = 0, y = 0, z = 0;
  constexpr float operator[](int axis) const { return axis == 0 ? x : (axis == 1 ? y : z); }
  constexpr float& operator[](int axis) { return axis == 0 ? x : (axis == 1 ? y : z); }
};

/// Primitive id reported for a ray that hits nothing.
inline constexpr std::int32_t invalid_prim = -1;

/// A batch of rays: origins and directions are `count` rows of 3 floats (x, y, z).
/// tmin/tmax are per-ray arrays with stride 1, or one value broadcast with stride 0.
/// A hit counts only when tmin < t < tmax (open interval). t is in units of the direction's
/// length, which need not be 1.
struct RayBatchView {
  const float* origins = nullptr;
  const float* directions = nullptr;
  const float* tmin = nullptr;
  std::size_t tmin_stride = 0;
  const float* tmax = nullptr;
  std::size_t tmax_stride = 0;
  std::size_t count = 0;

  Vec3f origin(std::size_t i) const { return {origins[3 * i], origins[3 * i + 1], origins[3 * i + 2]}; }
  Vec3f direction(std::size_t i) const {
    return {directions[3 * i], directions[3 * i + 1], directions[3 * i + 2]};
  }
  float t_min(std::size_t i) const { return tmin[i * tmin_stride]; }
  float t_max(std::size_t i) const { return tmax[i * tmax_stride]; }
};

/// Where closest-hit results go: `count` entries each (count of the ray batch).
/// On a miss: t = +inf, prim = invalid_prim, u = v = 0. Barycentrics follow
/// p = (1 - u - v) * v0 + u * v1 + v * v2.
struct HitBatchView {
  float* t = nullptr;
  std::int32_t* prim = nullptr;
  float* u = nullptr;
  float* v = nullptr;
};

/// Per-ray work counters, filled by the *_counted queries: count entries each.
struct CounterBatchView {
  std::uint32_t* nodes_visited = nullptr;     // nodes whose box the ray entered
  std::uint32_t* boxes_tested = nullptr;      // ray/box tests
  std::uint32_t* triangles_tested = nullptr;  // ray/triangle tests
};

}  // namespace hitscan
