// Build and query options. Every option has a default, a unit and a trade-off.
#pragma once

#include <cstdint>
#include <string>

namespace hitscan {

struct BuildOptions {
  /// Registered structure name; see hitscan::structures().
  std::string structure = "bvh2.median";
  /// Worker threads for the build; 0 = all hardware threads.
  unsigned threads = 0;
  /// Max triangles per BVH leaf; larger builds faster and uses fewer nodes, traces slower.
  std::uint32_t max_leaf_size = 4;
};

struct QueryOptions {
  /// Worker threads for a batch query; 0 = all hardware threads, 1 = the calling thread only.
  unsigned threads = 0;
};

}  // namespace hitscan
