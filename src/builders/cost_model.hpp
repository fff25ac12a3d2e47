// The surface area heuristic (MacDonald and Booth 1990): a ray that hits a node hits a child
// with probability area(child) / area(node), so a split of a node of area A into (A_L, N_L)
// and (A_R, N_R) costs C_node + (A_L N_L + A_R N_R) / A * C_triangle, against N * C_triangle
// for a leaf. Shared by every SAH builder and by the tree metrics.
#pragma once

#include <cstddef>
#include <cstdint>

namespace hitscan {

struct SahCosts {
  /// Cost of visiting an inner node (its box tests), in units of one ray/triangle test.
  float node = 1.0f;
  /// Cost of one ray/triangle test.
  float triangle = 1.0f;

  float leaf(std::size_t count) const { return static_cast<float>(count) * triangle; }
  /// The part of a split's cost that differs between the splits of one node: sweeps minimise
  /// this (no division per candidate), then turn the winner into a cost with split().
  static float split_weight(float left_area, std::size_t left_count, float right_area,
                            std::size_t right_count) {
    return left_area * static_cast<float>(left_count) +
           right_area * static_cast<float>(right_count);
  }
  /// Split cost from half-areas (any common scale; only ratios matter).
  float split(float parent_area, float weight) const {
    return node + weight / parent_area * triangle;
  }
};

struct Bvh2;

/// (C_node * sum of inner areas + C_triangle * sum of leaf area * leaf count) / root area:
/// the expected cost of a ray that hits the root box, in units of one triangle test. Areas in
/// double (Aabb::precise_half_area). Used by the metrics and by the optimiser's report.
double sah_cost(const Bvh2& bvh, const SahCosts& costs);

}  // namespace hitscan
