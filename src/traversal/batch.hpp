// The per-ray loop every single-ray kernel shares: read ray i of a batch into a RayQuery,
// trace it, and write its hit (or occlusion flag) and, when counted, its work counters.
#pragma once

#include <cstdint>
#include <limits>
#include <type_traits>

#include "hitscan/types.hpp"
#include "traversal/hit_policy.hpp"

namespace hitscan {

HITSCAN_INLINE RayQuery ray_query(const RayBatchView& rays, std::size_t i) {
  RayQuery q;
  q.org = rays.origin(i);
  q.dir = rays.direction(i);
  q.tmin = rays.t_min(i);
  q.tmax = rays.t_max(i);
  q.exclude = rays.excluded(i);
  return q;
}

/// Writes ray i's answer: its hit (ClosestHit: t, u, v of prim, when found) or occlusion flag
/// (AnyHit), and its counters.
template <typename Policy, typename Counters>
HITSCAN_INLINE void store_answer(std::size_t i, bool found, float t, float u, float v,
                                 std::uint32_t prim, const Counters& c, const HitBatchView& hits,
                                 std::uint8_t* out, const CounterBatchView* counters) {
  if constexpr (Policy::stop_at_first_hit) {
    out[i] = found ? 1 : 0;
  } else {
    hits.t[i] = found ? t : std::numeric_limits<float>::infinity();
    hits.prim[i] = found ? static_cast<std::int32_t>(prim) : invalid_prim;
    if (hits.u) hits.u[i] = found ? u : 0.0f;
    if (hits.v) hits.v[i] = found ? v : 0.0f;
  }
  if constexpr (std::is_same_v<Counters, RayCounters>) {
    if (counters->nodes_visited) counters->nodes_visited[i] = c.nodes;
    if (counters->boxes_tested) counters->boxes_tested[i] = c.boxes;
    if (counters->triangles_tested) counters->triangles_tested[i] = c.triangles;
  }
}

template <typename Policy, typename Counters>
HITSCAN_INLINE void store_result(std::size_t i, const RayQuery& q, const Counters& c,
                                 const HitBatchView& hits, std::uint8_t* out,
                                 const CounterBatchView* counters) {
  store_answer<Policy>(i, q.found(), q.hit.t, q.hit.u, q.hit.v, q.prim, c, hits, out, counters);
}

/// Runs trace(RayQuery&, Counters&) on rays [begin, end). ClosestHit writes hits, AnyHit out.
template <typename Policy, typename Counters, typename Trace>
HITSCAN_INLINE void trace_batch(const RayBatchView& rays, std::size_t begin, std::size_t end,
                                const HitBatchView& hits, std::uint8_t* out,
                                const CounterBatchView* counters, Trace&& trace) {
  for (std::size_t i = begin; i < end; ++i) {
    RayQuery q = ray_query(rays, i);
    Counters c;
    trace(q, c);
    store_result<Policy>(i, q, c, hits, out, counters);
  }
}

/// Runs trace(RayQuery&, NoCounters&) with the AllHits policy on rays [begin, end), every hit
/// going to sink.
template <typename Trace>
void trace_all_batch(const RayBatchView& rays, std::size_t begin, std::size_t end, HitSink& sink,
                     Trace&& trace) {
  for (std::size_t i = begin; i < end; ++i) {
    RayQuery q = ray_query(rays, i);
    q.sink = &sink;
    NoCounters c;
    sink.begin_ray();
    trace(q, c);
    sink.end_ray(i, q);
  }
}

}  // namespace hitscan
