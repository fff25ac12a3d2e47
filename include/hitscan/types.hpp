// Plain value types shared by the whole public API: points, ray batches and hit batches.
// Batches are views over caller-owned arrays (no copies), in the layout numpy uses for (N, 3).
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>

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
/// A hit counts only when tmin < t < tmax (open interval; tmin <= t with include_tmin). t is in
/// units of the direction's length, which need not be 1.
struct RayBatchView {
  const float* origins = nullptr;
  const float* directions = nullptr;
  const float* tmin = nullptr;
  std::size_t tmin_stride = 0;
  const float* tmax = nullptr;
  std::size_t tmax_stride = 0;
  std::size_t count = 0;
  /// A hit at exactly t = tmin counts too: a ray that starts on a surface reports it at t = 0.
  bool include_tmin = false;
  /// Optional, count entries: a triangle ray i never reports (the one a secondary ray leaves:
  /// robust where an offset along the normal is not), or invalid_prim for none.
  const std::int32_t* exclude_prim = nullptr;

  Vec3f origin(std::size_t i) const { return {origins[3 * i], origins[3 * i + 1], origins[3 * i + 2]}; }
  Vec3f direction(std::size_t i) const {
    return {directions[3 * i], directions[3 * i + 1], directions[3 * i + 2]};
  }
  /// The triangle ray i skips, as the kernels compare ids (none: the largest uint32).
  std::uint32_t excluded(std::size_t i) const {
    return exclude_prim ? static_cast<std::uint32_t>(exclude_prim[i]) : 0xffffffffu;
  }
  /// The open interval's start as the kernels read it (just below tmin with include_tmin).
  float t_min(std::size_t i) const {
    const float t = tmin[i * tmin_stride];
    return include_tmin ? std::nextafter(t, -std::numeric_limits<float>::infinity()) : t;
  }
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
