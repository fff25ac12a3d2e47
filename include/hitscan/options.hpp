// Build and query options. Every option has a default, a unit and a trade-off; the presets
// fast(), balanced() and best() pick a structure and its options together.
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>

namespace hitscan {

/// The caller's hold on a running build or query: stop it early, hear how far a build is.
///
/// Set `stop` from any thread, or give `poll`: the call runs it on its own thread between
/// pieces of work, at most every 20 ms, and stops when it returns true (the Python bindings
/// check for Ctrl-C there). The call then throws Error(ErrorCode::interrupted) within one
/// piece of work (a chunk of rays, a node of a build): a query leaves its outputs partly
/// written, a build leaves nothing behind.
///
/// `progress`, if given, hears a build's stages (e.g. "bvh2.binned", then "bvh2.optimized")
/// and the share of each done, in [0, 1], or -1 where a stage cannot tell (an optimisation
/// that runs until it converges). It runs like `poll`: on the calling thread, at most every
/// 20 ms, and once with 1 when a stage ends. Collapsing to a wide tree has no checks and
/// reports nothing.
struct Interrupt {
  std::atomic<bool> stop{false};
  std::function<bool()> poll;
  std::function<void(const char* stage, double done)> progress;
};

struct BuildOptions {
  /// Registered structure name; see hitscan::structures(). The default, bvh8, is the fastest
  /// to trace on every ray kind measured (docs/results/).
  std::string structure = "bvh8";
  /// Worker threads for the build; 0 = all usable cores.
  unsigned threads = 0;
  /// Max triangles per BVH leaf (1..65535). Median: nodes this small become leaves. SAH
  /// builders: larger nodes are always split. Larger builds faster, traces slower.
  /// kdtree.sah: larger cells are split where the best plane leaves each side fewer
  /// triangles; octree: larger cells are split. Both stop at their depth limit.
  std::uint32_t max_leaf_size = 4;
  /// SAH builders, kdtree.sah: nodes this small always become leaves (1..max_leaf_size).
  std::uint32_t min_leaf_size = 1;
  /// bvh2.binned: centroid bins per axis (2..4096); more finds better splits, builds slower.
  std::uint32_t bin_count = 16;
  /// SAH cost of visiting an inner node, in units of one ray/triangle test (>= 0). Higher
  /// gives shallower trees with bigger leaves.
  float traversal_cost = 1.0f;
  /// SAH cost of one ray/triangle test (> 0). Only its ratio to traversal_cost matters.
  float intersection_cost = 1.0f;
  /// bvh2.sbvh: spatial splits are tried at nodes whose object split leaves children that
  /// overlap by more than this fraction of the root's surface area (0..1; 0 = everywhere,
  /// 1 = never, which gives the binned SAH tree). Lower finds more splits, builds slower.
  float spatial_alpha = 1e-5f;
  /// bvh2.sbvh: equal-width candidate planes per axis for the spatial splits (2..4096).
  std::uint32_t spatial_bins = 32;
  /// bvh2.sbvh: at most this many leaf references per triangle (1..16), which bounds the
  /// memory spatial splits may add; 1 allows none.
  float reference_budget = 2.0f;
  /// bvh2.optimized: the binary BVH that insertion-based optimisation improves (any bvh2.*
  /// but bvh2.optimized itself); its options above apply.
  std::string optimize_from = "bvh2.binned";
  /// bvh2.optimized: stop after this many batches of reinsertions (0 = when three batches in
  /// a row each improve the SAH cost by less than 0.1%).
  std::uint32_t optimize_iterations = 0;
  /// bvh2.optimized: stop after this many seconds of optimisation (0 = no limit). A time
  /// limit makes the tree depend on the machine's speed; an iteration limit does not.
  double optimize_seconds = 0.0;
  /// bvh4, bvh8: the binary BVH that is collapsed into the wide one (any bvh2.* structure);
  /// its options above apply. The default, a binned SAH tree improved by reinsertion, traces
  /// diffuse and random rays faster than the plain binned tree on the architectural scenes,
  /// for twice its build time (docs/results/better_trees_*.txt).
  std::string collapse_from = "bvh2.optimized";
  /// bvh4, bvh8: instruction set of the traversal kernels: "auto" (the widest this CPU runs),
  /// "scalar", "sse4", "avx2" or "avx512". Naming one the CPU lacks is an error.
  std::string kernel = "auto";
  /// bvh4, bvh8: trace each group of 16 consecutive rays that share their direction signs
  /// and dominant axis (camera rays in scanline or tile order, shadow rays towards one
  /// light) as a packet, and windows of up to 32k rays that look like diffuse bounces
  /// (neighbours starting close together, pointing anywhere) in an order that groups them
  /// so (answers still in the caller's order; 2-3 MB of buffers kept per thread); false
  /// traces every ray alone, in the given order. The hits are the same either way.
  bool packets = true;
  /// cuda.bvh2: speculative while-while traversal (Aila and Laine 2009: a ray that finds a
  /// leaf goes on down the tree until its whole warp has one, so leaves are tested with more
  /// lanes busy); false is the plain while-while loop. Same hits either way.
  bool gpu_speculative = true;
  /// cuda.bvh2: sort each query's rays on the device by a Morton key of origin and direction
  /// (Garanzha and Loop 2010) and scatter the results back. Pays a key pass and a radix sort
  /// to make incoherent (diffuse, random) rays coherent within a warp. Same hits either way.
  bool gpu_sort_rays = false;
  /// cuda.bvh2: persistent threads (as many warps as fit on the device, each fetching 32
  /// rays at a time) instead of one thread per ray. Same hits either way.
  bool gpu_persistent = false;
  /// Optional: lets another thread or a signal stop the build (see Interrupt). Not owned.
  Interrupt* interrupt = nullptr;

  /// Quickest build: bvh8 from a binned SAH with 8 bins, leaves up to 8 triangles, no
  /// optimisation.
  static BuildOptions fast() {
    BuildOptions o;
    o.bin_count = 8;
    o.max_leaf_size = 8;
    o.collapse_from = "bvh2.binned";
    return o;
  }
  /// The default: bvh8 collapsed from a binned SAH tree (16 bins) improved by reinsertion
  /// until converged. Its build time against Embree 3's: docs/results/build_speed.txt.
  static BuildOptions balanced() { return BuildOptions{}; }
  /// Best tree, slowest build: bvh8 collapsed from an SBVH improved by reinsertion, the
  /// lowest SAH cost and EPO on every scene measured, for several times the default's build
  /// time and a trace gain within the noise on most ray kinds (its build cost next to its
  /// gain: docs/results/build_speed.txt and better_trees_*.txt).
  static BuildOptions best() {
    BuildOptions o;
    o.optimize_from = "bvh2.sbvh";
    return o;
  }
};

/// What Accel::update does with the stored tree once the mesh's vertices have moved.
enum class Rebuild {
  /// Refit, then rebuild when the refitted tree's SAH cost per unit of surface exceeds
  /// max_sah_growth times its cost when it was built (AccelStats::sah_growth: the refit's
  /// boxes grow as triangles move apart).
  automatic,
  /// Refit only: keep the tree's topology, however much it degrades.
  never,
  /// Rebuild from scratch with the build's options.
  always,
};

/// Accel::update. Structures with no tree to refit (naive, dacrt, dacrt.sampled, cuda.bvh2)
/// and the space subdivisions (kdtree.sah, octree, whose cells cannot follow triangles) are
/// rebuilt whatever the policy.
struct UpdateOptions {
  Rebuild rebuild = Rebuild::automatic;
  /// Rebuild::automatic: the sah_growth that triggers a rebuild (>= 1). Lower rebuilds
  /// sooner: faster queries, slower updates.
  double max_sah_growth = 1.5;
  /// Worker threads for the refit or rebuild; 0 = all usable cores.
  unsigned threads = 0;
  /// Optional: lets another thread stop a rebuild (see Interrupt); the Accel is then left as
  /// it was before the call. Not owned. A refit is not interruptible (it is one pass).
  Interrupt* interrupt = nullptr;
};

struct QueryOptions {
  /// Worker threads for a batch query; 0 = all usable cores, 1 = the calling thread only.
  unsigned threads = 0;
  /// Optional: lets another thread or a signal stop the query (see Interrupt). Not owned.
  Interrupt* interrupt = nullptr;
};

/// How intersect_all() and count_hits() count a ray through an edge or vertex that several
/// triangles share (same positions, whatever the indices): `shared` reports that crossing once,
/// by the triangle of smallest (t, prim); `none` reports every triangle the watertight test
/// hits there.
enum class Dedup { none, shared };

struct AllHitsOptions {
  /// Per ray, the nearest crossings only (after Dedup), in (t, prim) order; 0 = all of them.
  std::size_t max_hits = 0;
  Dedup dedup = Dedup::shared;
};

}  // namespace hitscan
