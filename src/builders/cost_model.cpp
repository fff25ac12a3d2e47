#include "builders/cost_model.hpp"

#include "layouts/bvh2.hpp"

namespace hitscan {

double sah_cost(const Bvh2& bvh, const SahCosts& costs) {
  if (bvh.nodes.empty()) return 0.0;
  const double root = bvh.nodes[0].box.precise_half_area();
  if (!(root > 0)) return costs.leaf(bvh.prim_ids.size());
  double inner = 0, leaves = 0;
  for (const Bvh2Node& n : bvh.nodes) {
    const double a = n.box.precise_half_area();
    if (n.is_leaf()) leaves += a * n.count;
    else inner += a;
  }
  return (costs.node * inner + costs.triangle * leaves) / root;
}

}  // namespace hitscan
