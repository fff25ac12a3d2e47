#include "traversal/ray_order.hpp"

#include <algorithm>
#include <array>
#include <cmath>

namespace hitscan {

namespace {

constexpr int cell_bits = 7;  // per axis: a 128^3 grid over the scene box
constexpr int digit_bits = 13;
constexpr std::uint32_t digit_mask = (1u << digit_bits) - 1u;
// The key: 24 (octant, axis) groups above the Morton code; two radix passes cover it.
static_assert(24u << (3 * cell_bits) <= 1u << (2 * digit_bits));

/// cell_spread[c]: the bits of c moved to every third position (Morton interleaving).
constexpr std::array<std::uint32_t, 1u << cell_bits> cell_spread = [] {
  std::array<std::uint32_t, 1u << cell_bits> t{};
  for (std::uint32_t c = 0; c < t.size(); ++c)
    for (int b = 0; b < cell_bits; ++b) t[c] |= ((c >> b) & 1u) << (3 * b);
  return t;
}();

std::uint32_t octant(const float* d) {
  return std::uint32_t(std::signbit(d[0])) | std::uint32_t(std::signbit(d[1])) << 1 |
         std::uint32_t(std::signbit(d[2])) << 2;
}

}  // namespace

std::size_t ray_order_window(std::size_t count) {
  return std::clamp<std::size_t>(count / 32 / 16 * 16, 256, ray_order_max_rays);
}

bool worth_reordering(const RayBatchView& rays, std::size_t begin, std::size_t end,
                      const Aabb& scene) {
  if (end - begin < ray_order_min_rays) return false;
  const Vec3f e = scene.extent();
  // Neighbours from one surface lie far closer than this; rays from anywhere, farther.
  const float near = std::max(e.x, std::max(e.y, e.z)) / 16.0f;
  const std::size_t sample = std::min<std::size_t>(end - begin, 257);
  std::size_t same_octant = 0, close = 0;
  for (std::size_t i = begin; i + 1 < begin + sample; ++i) {
    const float* o = rays.origins + 3 * i;
    same_octant += octant(rays.directions + 3 * i) == octant(rays.directions + 3 * i + 3);
    close += std::abs(o[3] - o[0]) <= near && std::abs(o[4] - o[1]) <= near &&
             std::abs(o[5] - o[2]) <= near;
  }
  const std::size_t pairs = sample - 1;
  return 2 * same_octant <= pairs && 2 * close >= pairs;
}

void reorder_rays(const RayBatchView& rays, std::size_t begin, std::size_t end,
                  const Aabb& scene, std::vector<std::uint32_t>& order) {
  const std::size_t n = end - begin;
  thread_local std::vector<std::uint32_t> keys, keys_low_sorted, index_low_sorted;
  keys.resize(n), keys_low_sorted.resize(n), index_low_sorted.resize(n), order.resize(n);
  const Vec3f e = scene.extent();
  const float cells = float(1u << cell_bits);
  const float scale[3] = {e.x > 0 ? cells / e.x : 0.0f, e.y > 0 ? cells / e.y : 0.0f,
                          e.z > 0 ? cells / e.z : 0.0f};
  const float lo[3] = {scene.lo.x, scene.lo.y, scene.lo.z};
  std::array<std::uint32_t, 1u << digit_bits> low{}, high{};
  for (std::size_t k = 0; k < n; ++k) {
    const float* o = rays.origins + 3 * (begin + k);
    std::uint32_t morton = 0;
    for (int a = 0; a < 3; ++a) {  // origins outside the box go to its border cells
      const float c = std::clamp((o[a] - lo[a]) * scale[a], 0.0f, cells - 1.0f);
      morton |= cell_spread[std::uint32_t(c)] << a;
    }
    const float* d = rays.directions + 3 * (begin + k);
    // largest_axis's choice without its branches, which random directions mispredict (perf
    // put the largest share of this loop on them): 0, else 1 or 2.
    const float ax = std::abs(d[0]), ay = std::abs(d[1]), az = std::abs(d[2]);
    const std::uint32_t not_x = std::uint32_t(!(ax >= ay)) | std::uint32_t(!(ax >= az));
    const std::uint32_t axis = not_x * (2u - std::uint32_t(ay >= az));
    const std::uint32_t key = (octant(d) * 3u + axis) << (3 * cell_bits) | morton;
    keys[k] = key;
    ++low[key & digit_mask], ++high[key >> digit_bits];
  }
  // Two stable counting passes (least significant digit first).
  std::uint32_t sum_low = 0, sum_high = 0;
  for (std::size_t d = 0; d < low.size(); ++d) {
    const std::uint32_t l = low[d], h = high[d];
    low[d] = sum_low, high[d] = sum_high;
    sum_low += l, sum_high += h;
  }
  for (std::size_t k = 0; k < n; ++k) {
    const std::uint32_t at = low[keys[k] & digit_mask]++;
    keys_low_sorted[at] = keys[k];
    index_low_sorted[at] = std::uint32_t(k);
  }
  for (std::size_t k = 0; k < n; ++k)
    order[high[keys_low_sorted[k] >> digit_bits]++] = index_low_sorted[k];
}

void ReorderedWindow::gather(const RayBatchView& rays, std::size_t begin, std::size_t end,
                             const Aabb& scene) {
  reorder_rays(rays, begin, end, scene, order_);
  const std::size_t n = end - begin;
  begin_ = begin;
  origins_.resize(3 * n), directions_.resize(3 * n), tmin_.resize(n), tmax_.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    const std::size_t i = begin + order_[k];
    for (int a = 0; a < 3; ++a) {
      origins_[3 * k + std::size_t(a)] = rays.origins[3 * i + std::size_t(a)];
      directions_[3 * k + std::size_t(a)] = rays.directions[3 * i + std::size_t(a)];
    }
    tmin_[k] = rays.tmin[i * rays.tmin_stride], tmax_[k] = rays.tmax[i * rays.tmax_stride];
  }
  view_ = rays;
  view_.origins = origins_.data(), view_.directions = directions_.data();
  view_.tmin = tmin_.data(), view_.tmin_stride = 1;
  view_.tmax = tmax_.data(), view_.tmax_stride = 1;
  view_.count = n;
  if (rays.exclude_prim) {
    exclude_.resize(n);
    for (std::size_t k = 0; k < n; ++k) exclude_[k] = rays.exclude_prim[begin + order_[k]];
    view_.exclude_prim = exclude_.data();
  }
}

HitBatchView ReorderedWindow::hits(const HitBatchView& caller) {
  const std::size_t n = view_.count;
  HitBatchView h;
  if (caller.t) t_.resize(n), h.t = t_.data();
  if (caller.prim) prim_.resize(n), h.prim = prim_.data();
  if (caller.u) u_.resize(n), h.u = u_.data();
  if (caller.v) v_.resize(n), h.v = v_.data();
  return h;
}

std::uint8_t* ReorderedWindow::occluded(const std::uint8_t* caller) {
  if (!caller) return nullptr;
  occluded_.resize(view_.count);
  return occluded_.data();
}

const CounterBatchView* ReorderedWindow::counters(const CounterBatchView* caller) {
  if (!caller) return nullptr;
  const std::size_t n = view_.count;
  counters_ = {};
  if (caller->nodes_visited) nodes_.resize(n), counters_.nodes_visited = nodes_.data();
  if (caller->boxes_tested) boxes_.resize(n), counters_.boxes_tested = boxes_.data();
  if (caller->triangles_tested) triangles_.resize(n), counters_.triangles_tested = triangles_.data();
  return &counters_;
}

void ReorderedWindow::scatter(const HitBatchView& hits, std::uint8_t* out,
                              const CounterBatchView* counters) const {
  const std::size_t n = view_.count;
  const auto put = [&](auto* to, const auto& from) {
    if (to)
      for (std::size_t k = 0; k < n; ++k) to[begin_ + order_[k]] = from[k];
  };
  put(hits.t, t_), put(hits.prim, prim_), put(hits.u, u_), put(hits.v, v_);
  put(out, occluded_);
  if (counters) {
    put(counters->nodes_visited, nodes_), put(counters->boxes_tested, boxes_);
    put(counters->triangles_tested, triangles_);
  }
}

}  // namespace hitscan
