// The build options as Python sees them, described once: hitscan.build()'s keywords, its
// docstring, the presets, the CLI's flags and the stats table are all generated from this
// list (hitscan.api reads it through _core.build_option_fields()). C++ users read
// include/hitscan/options.hpp; test_api checks that every BuildOptions field is here.
#pragma once

#include <cstdint>
#include <string>
#include <variant>

#include "hitscan/options.hpp"

namespace hitscan_py {

using hitscan::BuildOptions;

using BuildOptionMember =
    std::variant<std::uint32_t BuildOptions::*, float BuildOptions::*, double BuildOptions::*,
                 std::string BuildOptions::*, bool BuildOptions::*>;

struct BuildOptionField {
  const char* name;
  BuildOptionMember member;
  /// How Python checks a value before the library does: "count" (integer >= 0), "positive"
  /// (integer >= 1), "cost" (number >= 0), "positive_cost" (number > 0), "name" (a string),
  /// "switch" (True or False; on/off on the command line).
  const char* check;
  const char* help;
};

// structure and threads are build()'s own arguments (checked apart), not in this list.
inline constexpr BuildOptionField build_option_fields[] = {
    {"max_leaf_size", &BuildOptions::max_leaf_size, "positive",
     "max triangles per leaf (1..65535); larger builds faster, traces slower. kdtree.sah "
     "splits larger cells where its best plane leaves each side fewer triangles"},
    {"min_leaf_size", &BuildOptions::min_leaf_size, "positive",
     "SAH builders (kdtree.sah too) make a leaf of any node this small (1..max_leaf_size)"},
    {"bin_count", &BuildOptions::bin_count, "count",
     "bvh2.binned's bins per axis (2..4096); more bins, better splits, slower build"},
    {"traversal_cost", &BuildOptions::traversal_cost, "cost",
     "the SAH's cost of visiting an inner node, in triangle tests (>= 0); higher gives "
     "shallower trees with bigger leaves"},
    {"intersection_cost", &BuildOptions::intersection_cost, "positive_cost",
     "the SAH's cost of one triangle test (> 0); only its ratio to traversal_cost matters"},
    {"spatial_alpha", &BuildOptions::spatial_alpha, "cost",
     "bvh2.sbvh tries spatial splits where an object split's children overlap by more than "
     "this fraction of the root's area (0..1; 1 = never)"},
    {"spatial_bins", &BuildOptions::spatial_bins, "count",
     "bvh2.sbvh's candidate planes per axis for spatial splits (2..4096)"},
    {"reference_budget", &BuildOptions::reference_budget, "positive_cost",
     "bvh2.sbvh's most leaf references per triangle (1..16)"},
    {"optimize_from", &BuildOptions::optimize_from, "name",
     "bvh2.optimized's starting tree, any bvh2.* but itself"},
    {"optimize_iterations", &BuildOptions::optimize_iterations, "count",
     "bvh2.optimized stops after this many reinsertion batches (0: when the SAH cost stops "
     "improving)"},
    {"optimize_seconds", &BuildOptions::optimize_seconds, "cost",
     "bvh2.optimized stops after this many seconds (0: no limit); a time limit makes the tree "
     "depend on the machine's speed"},
    {"collapse_from", &BuildOptions::collapse_from, "name",
     "bvh4/bvh8's binary tree, collapsed into the wide one: any bvh2.* structure; the options "
     "above apply to it"},
    {"kernel", &BuildOptions::kernel, "name",
     "bvh4/bvh8's SIMD instruction set: auto (the widest this CPU runs) or one of "
     "hitscan.kernels()"},
    {"packets", &BuildOptions::packets, "switch",
     "bvh4/bvh8 trace each group of 16 consecutive rays sharing their direction signs and "
     "dominant axis as a packet (camera rays in scanline or tile order, shadow rays towards "
     "one light gain); the hits are the same either way"},
    {"gpu_speculative", &BuildOptions::gpu_speculative, "switch",
     "cuda.bvh2: speculative while-while traversal (Aila and Laine 2009); same hits either way"},
    {"gpu_sort_rays", &BuildOptions::gpu_sort_rays, "switch",
     "cuda.bvh2: sort each query's rays on the device by a Morton key of origin and direction "
     "(Garanzha and Loop 2010) to make incoherent rays coherent; same hits either way"},
    {"gpu_persistent", &BuildOptions::gpu_persistent, "switch",
     "cuda.bvh2: persistent threads fetching 32 rays at a time instead of one thread per ray; "
     "same hits either way"},
};

}  // namespace hitscan_py
