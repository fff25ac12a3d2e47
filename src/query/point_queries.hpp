// Point queries (Accel::closest_points, signed_distance, topology): a binary BVH over the mesh
// searched nearest first and pruned by the distance to each box, and the angle-weighted
// pseudo-normals that give a closest point's side (Baerentzen and Aanaes 2005). Built on the
// first point query, whatever structure the rays use, since they need their own tree.
#pragma once

#include <cstdint>
#include <limits>
#include <optional>
#include <unordered_map>
#include <vector>

#include "geometry/closest_point.hpp"
#include "hitscan/accel.hpp"
#include "layouts/bvh2.hpp"
#include "parallel/thread_pool.hpp"
#include "query/winding_number.hpp"

namespace hitscan {

struct ClosestPoint {
  std::uint32_t prim = std::numeric_limits<std::uint32_t>::max();  // none within reach
  ClosestOnTriangle on;

  bool found() const { return prim != std::numeric_limits<std::uint32_t>::max(); }
};

class PointQueries {
 public:
  PointQueries(const Mesh& mesh, ThreadPool& pool);

  /// The closest point of the mesh's non-degenerate triangles within sqrt(max_distance2) of p
  /// (reach included); of equally close triangles the lowest id.
  ClosestPoint closest(Vec3d p, double max_distance2) const;
  /// +1 when p lies outside the closed mesh as seen from its closest point c, -1 inside, 0 on
  /// the surface: the side of the pseudo-normal of the feature c lies on.
  int side(Vec3d p, const ClosestPoint& c) const;
  /// The generalised winding number at p (1 inside a closed outward mesh, 0 outside); see
  /// WindingNumbers::at for beta.
  double winding_number(Vec3d p, double beta) const { return winding_->at(p, beta); }
  const MeshTopology& topology() const { return topology_; }

 private:
  Vec3d edge_normal(std::uint32_t a, std::uint32_t b) const;

  const Mesh& mesh_;
  Bvh2 tree_;
  std::vector<Vec3d> face_normal_;    // unit, per face; zero for degenerate faces
  std::vector<std::uint32_t> weld_;   // vertex -> first vertex at the same position
  std::vector<Vec3d> vertex_normal_;  // angle-weighted sum of face normals, per welded vertex
  std::unordered_map<std::uint64_t, Vec3d> edge_normal_;  // by welded ends, sum of face normals
  MeshTopology topology_;
  double orientation_ = 1;  // -1 when the faces point inwards (negative volume)
  std::optional<WindingNumbers> winding_;  // over tree_, set once it is built
};

}  // namespace hitscan
