// The acceleration structure users build once and query many times. Queries are const and
// may be called from several threads at once on one Accel.
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "hitscan/mesh.hpp"
#include "hitscan/options.hpp"
#include "hitscan/types.hpp"

namespace hitscan {

struct AccelStats {
  std::string structure;
  std::string kernel;      // instruction set of the kernels in use; "" for single-kernel structures
  std::size_t triangles = 0;
  std::size_t nodes = 0;   // inner nodes plus leaves; 0 for structures without a stored tree
  std::size_t leaves = 0;
  std::size_t depth = 0;   // longest root-to-leaf path, the root counted as depth 1
  std::size_t memory_bytes = 0;  // structure plus its triangle copy, not the Mesh itself
  double build_seconds = 0;

  // Tree quality (BVHs; naive counts as one leaf holding every triangle). Costs are in units
  // of one ray/triangle test, with the build's traversal and intersection costs.
  double traversal_cost = 1, intersection_cost = 1;  // the constants used below
  double sah_cost = 0;  // expected cost of a ray through the root box (MacDonald-Booth)
  double epo = 0;       // end-point overlap (Aila, Karras and Laine 2013); NaN where undefined
  /// SAH predictions per ray that crosses the root box, ignoring early termination:
  double predicted_nodes_per_ray = 0;      // sum of node areas / root area (leaves included)
  double predicted_triangles_per_ray = 0;  // sum of leaf area * count / root area
  double average_leaf_depth = 0;
  std::vector<std::size_t> leaf_size_histogram;  // [k] = number of leaves with k triangles
  /// Structure-specific figures, by name.
  std::map<std::string, double> extra;

  /// Since the last build (Accel::update refits between builds): sah_cost above is the tree's
  /// cost now, build_sah_cost its cost when built, refits how many refits since. sah_growth
  /// is their ratio per unit of surface (each cost times the scene box's area over the
  /// triangles' total area): 1 after a build, unchanged by rigid motion and uniform scaling,
  /// above 1 as refitted leaves' triangles part (the cost relative to the box alone falls as
  /// parts fly apart and the box grows).
  double build_sah_cost = 0;
  double sah_growth = 1;
  std::size_t refits = 0;
};

/// What one Accel::update did (costs as in AccelStats).
struct UpdateReport {
  bool refitted = false;  // the tree's boxes were refitted to the new vertices
  bool rebuilt = false;   // rebuilt (after a refit where Rebuild::automatic found it degraded)
  double refit_sah_cost = 0;    // the SAH cost after the refit (0 when none)
  double refit_sah_growth = 0;  // and its growth since the build, per unit of surface
  double sah_cost = 0;          // the SAH cost now
  double build_sah_cost = 0;    // the SAH cost of the tree when it was last built
  double sah_growth = 1;        // sah_cost against build_sah_cost per unit of surface
  double seconds = 0;           // wall time of the update, validation included
};

/// One node of a stored tree, as Accel::node_boxes() lists them. For BVHs the box bounds what
/// lies under the node; for kd-trees and octrees it is the node's cell.
struct NodeBox {
  float lower[3] = {0, 0, 0};
  float upper[3] = {0, 0, 0};
  std::uint32_t depth = 0;       // the root is depth 0 (AccelStats::depth counts it as 1)
  bool leaf = false;
  std::uint32_t primitives = 0;  // triangle references under a leaf; 0 for inner nodes
};

/// Every hit of each ray of a batch (Accel::intersect_all), in CSR form: ray i's hits are
/// entries offsets[i] .. offsets[i + 1] - 1 of t, prim, u and v, sorted by t, then prim.
/// A triangle counts once per ray, even where a structure stores it in several leaves.
struct HitList {
  std::vector<std::uint64_t> offsets;  // rays + 1 entries, offsets[0] = 0
  std::vector<float> t, u, v;
  std::vector<std::int32_t> prim;
};

/// Where closest_points() writes: `count` entries each, point 3 floats per entry. For a query
/// point with no triangle within max_distance: point NaN, prim invalid_prim, u = v = 0,
/// distance +inf. Barycentrics as in HitBatchView.
struct ClosestPointBatchView {
  float* point = nullptr;
  std::int32_t* prim = nullptr;
  float* u = nullptr;
  float* v = nullptr;
  float* distance = nullptr;
};

/// The mesh's edges as the surface sees them: vertices at one position are one vertex, and
/// degenerate triangles take no part. Signed distances and inside tests need closed().
struct MeshTopology {
  std::size_t boundary_edges = 0;      // edges of one triangle only
  std::size_t non_manifold_edges = 0;  // edges of more than two triangles
  std::size_t misoriented_edges = 0;   // edges both of whose triangles run them the same way
  double volume = 0;                   // enclosed volume, negative when the faces point inwards
  bool closed() const {
    return boundary_edges == 0 && non_manifold_edges == 0 && misoriented_edges == 0;
  }
};

/// Accel::load and Accel::from_bytes.
struct LoadOptions {
  /// When given, a saved scene whose mesh differs from it (vertices or faces, bitwise) is
  /// refused (ErrorCode::io_error) instead of loaded.
  const Mesh* expected_mesh = nullptr;
  /// Worker threads for structures that are rebuilt on load (see Accel::to_bytes).
  unsigned threads = 0;
};

class Structure;  // implementation detail (src/query/structure.hpp)
class PointQueries;

class Accel {
 public:
  /// Builds the structure named in options over a copy of the mesh. Throws hitscan::Error for
  /// an unknown structure name or an invalid option.
  static Accel build(Mesh mesh, const BuildOptions& options = {});

  /// Closest hit in (tmin, tmax) for every ray. Throws hitscan::Error on invalid rays
  /// (NaN or infinite origins/directions, zero-length directions, NaN or negative tmin/tmax)
  /// before writing anything.
  void intersect(const RayBatchView& rays, const HitBatchView& hits,
                 const QueryOptions& options = {}) const;
  /// Any hit in (tmin, tmax): out[i] = 1 when ray i is blocked. Stops at the first hit found.
  void occluded(const RayBatchView& rays, std::uint8_t* out, const QueryOptions& options = {}) const;
  /// out[i] = 1 when the open segment p[i]..q[i] is unobstructed. p and q are count rows of
  /// 3 floats. Each end is trimmed by eps times the magnitude of the coordinates there (the
  /// largest |coordinate| of that point and of the scene's box), so that points lying on a
  /// surface do not shadow themselves at any scale (1e-6: 8 to 17 float spacings); pairs
  /// closer than the two trims, and pairs with p == q, are visible. eps = 0 tests the whole
  /// open segment.
  void visible(const float* p, const float* q, std::size_t count, float eps, std::uint8_t* out,
               const QueryOptions& options = {}) const;

  /// Every hit in (tmin, tmax) of every ray, one traversal per ray (see HitList, AllHitsOptions).
  /// Tree structures and naive answer it; others (dacrt, cuda.bvh2) throw hitscan::Error
  /// (ErrorCode::unsupported) naming the structure.
  HitList intersect_all(const RayBatchView& rays, const AllHitsOptions& all = {},
                        const QueryOptions& options = {}) const;
  /// out[i] = the number of crossings of ray i in (tmin, tmax), as intersect_all() would list
  /// them, without keeping them.
  void count_hits(const RayBatchView& rays, std::uint32_t* out, Dedup dedup = Dedup::shared,
                  const QueryOptions& options = {}) const;

  /// The closest point of the surface to each of `count` points (rows of 3 floats), within
  /// max_distance (+inf: any), of equally close triangles the lowest id; degenerate triangles
  /// are never closest. Computed in double precision. The first point query builds a binary
  /// BVH of its own (a binned SAH build), whatever the structure.
  void closest_points(const float* points, std::size_t count, float max_distance,
                      const ClosestPointBatchView& out, const QueryOptions& options = {}) const;
  /// Distance from each point to the surface, negative inside, 0 on it. On a closed mesh
  /// (topology().closed()) the side is that of the angle-weighted pseudo-normal at the closest
  /// point (Baerentzen and Aanaes 2005), exact for points near edges and vertices; faces
  /// pointing inwards (negative volume) are read as outwards. On any other mesh a point is
  /// inside where the magnitude of its winding number (beta = 2) is 1/2 or more.
  void signed_distance(const float* points, std::size_t count, float* out,
                       const QueryOptions& options = {}) const;
  /// The generalised winding number of the surface at each point (Jacobson et al. 2013): the
  /// solid angle it covers over 4 pi, signed by the faces' orientation. 1 inside a closed mesh
  /// whose faces point outwards (-1 inwards), 0 outside, a fraction near holes. A part of the
  /// mesh farther than beta times its radius counts by a second-order expansion of its
  /// dipoles (Barill et al. 2018), nearer ones exactly; the error falls as about beta^-3
  /// (worst on the bunny: 0.005 at 2, 0.001 at 3, 2.4e-4 at 4), the time grows as about
  /// beta^2.4, and beta = +inf sums every triangle exactly.
  void winding_number(const float* points, std::size_t count, float* out, float beta = 2.0f,
                      const QueryOptions& options = {}) const;
  /// Edges and enclosed volume (computed on the first call, with the point queries' tree).
  MeshTopology topology() const;

  /// Moves the vertices: `mesh` must have the faces the Accel was built with (same count, same
  /// indices; vertices may move, triangles may become or stop being degenerate). Refits the
  /// stored tree's boxes bottom up, keeping its topology (Wald, Boulos and Shirley 2007), or
  /// rebuilds, as options.rebuild says; the answers are those of the tree on the new
  /// positions either way. Throws hitscan::Error (ErrorCode::invalid_shape) for other faces,
  /// and on interruption of a rebuild, leaving the Accel as it was. Not to be called while
  /// another thread queries this Accel.
  UpdateReport update(Mesh mesh, const UpdateOptions& options = {});

  /// The Accel as bytes: a versioned, checksummed little-endian format holding the library
  /// version, the build options, the mesh, the figures and the stored tree (naive and dacrt
  /// store none, cuda.bvh2 keeps its tree on the device: from_bytes rebuilds those). metadata
  /// is the caller's own text, given back by metadata() after loading.
  std::vector<std::uint8_t> to_bytes(const std::string& metadata = {}) const;
  /// An Accel from to_bytes()'s bytes. Throws hitscan::Error (ErrorCode::io_error) naming the
  /// reason for bytes that are not a saved scene, of another format or library version,
  /// truncated or corrupted (checksum), a tree that is not valid for its mesh, or a mesh
  /// other than options.expected_mesh; kernels are chosen on this machine.
  static Accel from_bytes(const std::uint8_t* data, std::size_t size,
                          const LoadOptions& options = {});
  /// to_bytes() written to path (through a temporary file renamed over it, so that a failed
  /// write leaves any earlier file whole), and its inverse. Unreadable or unwritable paths
  /// throw hitscan::Error (ErrorCode::io_error).
  void save(const std::string& path, const std::string& metadata = {}) const;
  static Accel load(const std::string& path, const LoadOptions& options = {});
  /// The metadata a loaded Accel was saved with ("" for a built one).
  const std::string& metadata() const;
  /// The options it was built with (the caller's interrupt left out).
  const BuildOptions& build_options() const;

  /// intersect() and occluded() that also count the work done per ray. A separate kernel
  /// instance: the uncounted queries pay nothing for it.
  void intersect_counted(const RayBatchView& rays, const HitBatchView& hits,
                         const CounterBatchView& counters, const QueryOptions& options = {}) const;
  void occluded_counted(const RayBatchView& rays, std::uint8_t* out,
                        const CounterBatchView& counters, const QueryOptions& options = {}) const;

  /// Build figures and tree quality. The first call computes EPO (about a second per million
  /// triangles); later calls return the cached figures. An interrupted first call (see
  /// Interrupt; EPO is checked every 1024 triangles) throws and caches nothing.
  AccelStats stats(Interrupt* interrupt = nullptr) const;
  const Mesh& mesh() const;

  /// Every node of the stored tree, depth first (a node before its children), root first;
  /// as many as stats().nodes (a wide BVH's leaves are nodes of their own, each child one
  /// depth below its wide node). Throws hitscan::Error naming the structure for structures
  /// that store no tree (naive, dacrt, dacrt.sampled).
  std::vector<NodeBox> node_boxes() const;

  Accel(Accel&&) noexcept;
  Accel& operator=(Accel&&) noexcept;
  ~Accel();

 private:
  struct Impl;
  explicit Accel(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
  friend const Structure& accel_structure(const Accel& accel);  // for Instances
};

/// Names of every registered structure, in registry order.
std::vector<std::string> structures();

/// Every registered structure, in registry order, with "" where it can be built on this
/// machine and otherwise the reason ("hitscan was built without CUDA", "no CUDA device:
/// cudaGetDeviceCount returned ..."). structures() lists only the usable ones; building
/// another throws hitscan::Error (ErrorCode::unsupported) with its reason.
std::vector<std::pair<std::string, std::string>> structure_availability();

/// Instruction sets this CPU runs the SIMD kernels for, narrowest first ("scalar", "sse4",
/// "avx2", "avx512"): the values BuildOptions::kernel accepts besides "auto".
std::vector<std::string> kernels();

}  // namespace hitscan
