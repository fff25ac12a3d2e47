// Entry points of the wide-BVH kernels, one set per (width, instruction set). Each set is
// compiled in its own translation unit (traversal/wide_*.cpp) for its instruction set and
// chosen at run time; wide_kernels() hands back the set for an isa this build contains.
#pragma once

#include <cstddef>
#include <cstdint>

#include "hitscan/types.hpp"
#include "layouts/bvhn.hpp"
#include "simd/cpu.hpp"
#include "traversal/hit_policy.hpp"

namespace hitscan {

template <int N>
struct WideKernels {
  /// Closest hits for rays [begin, end); counts the work per ray when counters is not null.
  void (*intersect)(const BvhN<N>& bvh, const RayBatchView& rays, std::size_t begin,
                    std::size_t end, const HitBatchView& hits, const CounterBatchView* counters);
  /// Any hit for rays [begin, end): out[i] = 1 when blocked.
  void (*occluded)(const BvhN<N>& bvh, const RayBatchView& rays, std::size_t begin,
                   std::size_t end, std::uint8_t* out, const CounterBatchView* counters);
  /// The same, tracing each coherent group of 16 consecutive rays as a packet.
  decltype(intersect) intersect_packets;
  decltype(occluded) occluded_packets;
  /// Every hit of rays [begin, end), ray by ray (no packets), handed to sink.
  void (*intersect_all)(const BvhN<N>& bvh, const RayBatchView& rays, std::size_t begin,
                        std::size_t end, HitSink& sink);
};

/// The kernels of width N for isa; the caller checks cpu_supports(isa) first.
template <int N>
const WideKernels<N>& wide_kernels(Isa isa);

}  // namespace hitscan
