// The reference: every ray against every triangle, in id order.
#pragma once

#include <span>

#include "traversal/hit_policy.hpp"

namespace hitscan {

template <typename Policy, typename Counters>
void trace_naive(std::span<const Triangle> tris, RayQuery& q, Counters& counters) {
  const WatertightRay wr = WatertightRay::make(q.org, q.dir);
  with_dominant_axis(wr, [&]<int KZ>() {
    for (std::size_t i = 0; i < tris.size(); ++i)
      if (test_triangle<Policy, KZ>(wr, tris[i], static_cast<std::uint32_t>(i), q, counters))
        return;
  });
}

}  // namespace hitscan
