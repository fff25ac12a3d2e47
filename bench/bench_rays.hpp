// The generated ray sets of the drivers that link the library (hitscan_bench_trace, and
// hitscan_bench_build's --trace): a pinhole camera, random rays, and shadow rays from surface
// points to a light above the scene, with fixed seeds.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "geometry/vec.hpp"
#include "hitscan/accel.hpp"
#include "scenes.hpp"

namespace bench {

namespace ht = hitscan::test;
using hitscan::Vec3f;

struct RaySet {
  std::string name;
  ht::Rays rays;
  bool any_hit;  // occluded() instead of intersect()
};

inline std::vector<RaySet> make_ray_sets(const ht::Scene& scene, std::size_t n) {
  std::vector<RaySet> sets;
  const auto side = static_cast<std::size_t>(std::max(1.0, std::sqrt(double(n))));
  sets.push_back({"primary", ht::primary_rays(scene, side, side), false});
  ht::Rays random = ht::random_rays(scene, n, 11);
  std::fill(random.tmin.begin(), random.tmin.end(), 0.0f);  // plain (0, inf) rays
  std::fill(random.tmax.begin(), random.tmax.end(), ht::inf);
  sets.push_back({"random", std::move(random), false});
  // Shadow rays: surface points towards a light above the scene's box, segment (1e-4, 1).
  Vec3f lo, hi;
  scene.bounds(lo, hi);
  const Vec3f light = (lo + hi) * 0.5f + Vec3f{0.1f, 0.6f, 0.2f} * std::max(hi.y - lo.y, 1e-3f);
  const ht::Rays from = ht::rays_from_triangles(scene, n, 12);
  ht::Rays shadow;
  for (std::size_t i = 0; i < from.size(); ++i) {
    const Vec3f o = from.origin(i), d = light - o;
    if (d.x == 0 && d.y == 0 && d.z == 0) continue;
    shadow.add(o, d, 1e-4f, 1.0f);
  }
  sets.push_back({"shadow", std::move(shadow), true});
  return sets;
}

// Traces rays (occluded() if any_hit, else intersect()) into the caller's arrays; returns the
// hits. Each driver wraps it in a C-named, out-of-line function for callgrind --toggle-collect.
inline std::size_t trace_counting_hits(const hitscan::Accel* accel,
                                       const hitscan::RayBatchView* rays, int any_hit,
                                       unsigned threads, float* t, std::int32_t* prim,
                                       std::uint8_t* occ) {
  std::size_t hits = 0;
  if (any_hit) {
    accel->occluded(*rays, occ, {threads});
    for (std::size_t i = 0; i < rays->count; ++i) hits += occ[i];
  } else {
    accel->intersect(*rays, {t, prim, nullptr, nullptr}, {threads});
    for (std::size_t i = 0; i < rays->count; ++i) hits += prim[i] != hitscan::invalid_prim;
  }
  return hits;
}

}  // namespace bench
