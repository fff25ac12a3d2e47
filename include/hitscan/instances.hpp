// A two-level scene: built meshes (each an Accel, the bottom level) placed many times by
// affine transforms, under a top-level BVH over the instances' world boxes. Rays are
// transformed into each instance's space during the traversal, so one mesh placed a thousand
// times costs one tree, not a thousand.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "hitscan/accel.hpp"
#include "hitscan/options.hpp"
#include "hitscan/types.hpp"

namespace hitscan {

/// An affine map, 3x4 row major: world = m[r][0] x + m[r][1] y + m[r][2] z + m[r][3] for row r
/// (the layout of numpy's (3, 4) and of a 4x4 matrix without its last row).
struct Transform {
  float m[3][4] = {{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}};
};

/// Where instanced closest hits go: `count` entries each. prim is the triangle's id in its
/// instance's mesh, instance the instance's index; a miss has t = +inf, prim = instance =
/// invalid_prim, u = v = 0. u and v are barycentrics of the mesh's triangle (as in
/// HitBatchView); t is in units of the world ray's direction.
struct InstanceHitBatchView {
  float* t = nullptr;
  std::int32_t* prim = nullptr;
  std::int32_t* instance = nullptr;
  float* u = nullptr;
  float* v = nullptr;
};

/// Optional per-ray exclusion for instanced queries: ray i never reports triangle prim[i] of
/// instance instance[i] (the surface a secondary ray leaves); invalid_prim in either: none.
struct InstanceExclusion {
  const std::int32_t* prim = nullptr;
  const std::int32_t* instance = nullptr;
};

struct InstanceStats {
  std::size_t instances = 0;
  std::size_t meshes = 0;
  std::size_t triangles = 0;         // over every instance: what the flattened scene would hold
  std::size_t mesh_triangles = 0;    // over the distinct meshes: what is stored
  std::size_t top_nodes = 0;         // of the top-level BVH2
  std::size_t top_depth = 0;
  std::size_t top_memory_bytes = 0;  // top tree, transforms and world boxes
  std::size_t mesh_memory_bytes = 0; // the meshes' structures (each counted once)
  std::size_t memory_bytes = 0;      // both
  double top_build_seconds = 0;      // the last top-level build or refit
  double top_sah_cost = 0;           // SAH cost of the top level, instances as leaves of cost 1
  double top_build_sah_cost = 0;     // ... when it was last built
  std::size_t top_refits = 0;        // transform updates since that build
};

class Instances {
 public:
  /// Instance i places meshes[mesh_index[i]] by transforms[i]. The meshes may be shared with
  /// other scenes and are not changed. Throws hitscan::Error for a mesh_index out of range,
  /// non-finite or singular transforms, null meshes, or mismatched counts. Zero instances, and
  /// meshes without triangles, give a scene that nothing hits.
  static Instances build(std::vector<std::shared_ptr<const Accel>> meshes,
                         std::vector<Transform> transforms, std::vector<std::uint32_t> mesh_index,
                         unsigned threads = 0);

  /// Closest hit in (tmin, tmax) of every world-space ray (rays.exclude_prim must be null: use
  /// `exclude`). Rays are checked as Accel::intersect checks them, before anything is written.
  void intersect(const RayBatchView& rays, const InstanceHitBatchView& hits,
                 const QueryOptions& options = {}, const InstanceExclusion& exclude = {}) const;
  /// Any hit in (tmin, tmax): out[i] = 1 when ray i is blocked.
  void occluded(const RayBatchView& rays, std::uint8_t* out, const QueryOptions& options = {},
                const InstanceExclusion& exclude = {}) const;
  /// out[i] = 1 when the open segment p[i]..q[i] is unobstructed, its ends trimmed as
  /// Accel::visible trims them (eps times the magnitude of the coordinates there, the scene's
  /// world box included).
  void visible(const float* p, const float* q, std::size_t count, float eps, std::uint8_t* out,
               const QueryOptions& options = {}) const;

  /// New transforms for every instance (count = instances()): the meshes stay as they are,
  /// the top level is refitted to the new world boxes, or rebuilt as options.rebuild says
  /// (Rebuild::automatic: when its SAH cost per unit of instance surface grew past
  /// max_sah_growth). Throws hitscan::Error on bad transforms, changing nothing.
  UpdateReport set_transforms(const std::vector<Transform>& transforms,
                              const UpdateOptions& options = {});

  std::size_t instances() const;
  std::size_t meshes() const;
  const Accel& mesh(std::size_t k) const;
  const std::shared_ptr<const Accel>& shared_mesh(std::size_t k) const;
  const Transform& transform(std::size_t i) const;
  std::uint32_t mesh_index(std::size_t i) const;
  /// The scene's world box (around every instance's; empty when there is none).
  void world_bounds(float lower[3], float upper[3]) const;
  InstanceStats stats() const;

  Instances(Instances&&) noexcept;
  Instances& operator=(Instances&&) noexcept;
  ~Instances();

 private:
  struct Impl;
  explicit Instances(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace hitscan
