// Reordering a window of incoherent secondary rays so that packets form (the ray sorting of
// Pharr et al. 1997 and Garanzha and Loop 2010, done per window on the CPU): rays whose
// origins lie close to their neighbours' but whose directions point anywhere (diffuse
// bounces and ambient-occlusion rays from neighbouring pixels) are traced in the order of
// (direction octant and dominant axis, Morton code of the origin's cell), so that 16
// consecutive rays share both and start close together: the packet kernels treat them as
// coherent.
// The answers go back to each ray's own index: the caller's order is untouched.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "geometry/aabb.hpp"
#include "hitscan/types.hpp"

namespace hitscan {

/// Fewest rays in a window worth sorting: below it too few rays share an octant and a cell.
inline constexpr std::size_t ray_order_min_rays = 2048;

/// Most rays reordered together: enough for groups of 16 to form, few enough that the
/// window's rays stay in L2 while it is traced.
inline constexpr std::size_t ray_order_max_rays = 32768;

/// Rays per chunk of a query over the wide structures (their ray_grain): whole windows where
/// the batch is large, with enough chunks left for the threads to share.
std::size_t ray_order_window(std::size_t count);

/// True when rays [begin, end) look like diffuse bounces: at most half of the neighbouring
/// pairs in the window's first rays share their direction signs, and most start within a
/// small share of the scene box of each other. Coherent rays (camera, shadow rays to one
/// light) and rays from anywhere (origins all over the scene) keep their order.
bool worth_reordering(const RayBatchView& rays, std::size_t begin, std::size_t end,
                      const Aabb& scene);

/// The rays begin..end-1, as offsets from begin, in the order (octant, dominant axis of the
/// direction, Morton code of the origin in a 2^7 grid over the scene box): the packet
/// kernels' coherent path needs both the octant and the axis shared. Stable, so that rays of
/// one cell keep their given order. end - begin must be below 2^32.
void reorder_rays(const RayBatchView& rays, std::size_t begin, std::size_t end,
                  const Aabb& scene, std::vector<std::uint32_t>& order);

/// One window's rays copied in reorder_rays' order, with room for their answers: the
/// kernels trace the copy front to back (its reads and writes stay sequential, as with rays
/// given in a good order), and scatter() returns each answer to its ray's index.
class ReorderedWindow {
 public:
  /// Sorts rays [begin, end) and copies them, with their bounds and excluded triangles.
  void gather(const RayBatchView& rays, std::size_t begin, std::size_t end, const Aabb& scene);
  const RayBatchView& rays() const { return view_; }
  /// Where the copy's answers go: arrays like the caller's (null where the caller's are).
  HitBatchView hits(const HitBatchView& caller);
  std::uint8_t* occluded(const std::uint8_t* caller);
  const CounterBatchView* counters(const CounterBatchView* caller);
  /// The copy's answers written to the caller's arrays, each at its ray's index.
  void scatter(const HitBatchView& hits, std::uint8_t* out, const CounterBatchView* counters) const;

 private:
  std::vector<std::uint32_t> order_;  // copy k is ray begin_ + order_[k]
  std::size_t begin_ = 0;
  std::vector<float> origins_, directions_, tmin_, tmax_, t_, u_, v_;
  std::vector<std::int32_t> exclude_, prim_;
  std::vector<std::uint8_t> occluded_;
  std::vector<std::uint32_t> nodes_, boxes_, triangles_;
  CounterBatchView counters_;
  RayBatchView view_;
};

}  // namespace hitscan
