// Spatial-split BVH2 builder (SBVH; Stich, Friedrich and Dietrich 2009): the binned SAH
// builder's object splits, plus kd-tree-like spatial splits that cut the triangles straddling
// a plane in two references with tight boxes, where the object split's children overlap.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "builders/cost_model.hpp"
#include "builders/prim_ref.hpp"
#include "geometry/triangle.hpp"
#include "hitscan/options.hpp"
#include "layouts/bvh2.hpp"
#include "parallel/thread_pool.hpp"

namespace hitscan {

struct SpatialSplitConfig {
  /// Centroid bins per axis for the object splits (as the binned builder).
  std::uint32_t bin_count = 16;
  /// Equal-width bins per axis for the spatial splits.
  std::uint32_t spatial_bins = 32;
  /// Spatial splits are tried only where the object split's children overlap by more than
  /// alpha times the root's surface area (0: everywhere; 1: never, a plain binned SAH tree).
  float alpha = 1e-5f;
  /// At most this many references per triangle in the whole tree (>= 1): bounds the memory.
  float reference_budget = 2.0f;
  std::uint32_t min_leaf_size = 1;
  std::uint32_t max_leaf_size = 8;
  SahCosts costs;
  /// Threads for the build (0 = all); the tree is the same for any count.
  unsigned threads = 0;
  /// Lets the caller stop the build (hitscan/options.hpp); null: never stops.
  Interrupt* interrupt = nullptr;
};

/// tris are the mesh's triangles in mesh order (refs[i].id indexes them; degenerate ones, with
/// NaN vertices, are never cut). refs holds one reference per triangle on entry. The leaves of
/// the result may reference a triangle several times (never twice in one leaf), so
/// bvh.prim_ids can be longer than the triangle count.
Bvh2 build_spatial_split(std::vector<PrimRef>& refs, std::span<const Triangle> tris,
                         const SpatialSplitConfig& config, ThreadPool& pool);

/// The boxes of the parts of a triangle either side of the plane x[axis] = pos, each clipped
/// to `box` (the part of the triangle a reference stands for); an empty box where nothing of
/// the triangle lies on that side inside `box`.
void split_triangle_box(const Triangle& tri, const Aabb& box, int axis, float pos, Aabb& left,
                        Aabb& right);

}  // namespace hitscan
