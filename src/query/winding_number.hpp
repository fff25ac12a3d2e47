// Generalised winding numbers (Jacobson, Kavan and Sorkine-Hornung 2013): the signed solid
// angle of the surface seen from a point, over 4 pi. 1 inside a closed mesh whose faces point
// outwards, 0 outside, and in between a smooth measure of inside-ness for meshes with holes,
// gaps or overlaps, where inside has no exact meaning.
//
// Summed over a BVH as Barill, Dickson, Schmidt, Levin and Jacobson 2018 do: a node whose
// centre lies farther than beta times its radius from the point counts by a Taylor expansion
// of its triangles' dipoles to second order, a nearer node by its
// children, a leaf triangle by triangle with the exact solid angle.
#pragma once

#include <cstdint>
#include <vector>

#include "geometry/closest_point.hpp"
#include "hitscan/mesh.hpp"
#include "layouts/bvh2.hpp"

namespace hitscan {

/// Solid angle of the triangle a, b, c (corners relative to the viewpoint), positive when the
/// viewpoint lies behind it (on the side its right-handed normal points away from); in
/// (-2 pi, 2 pi), 0 for a viewpoint in the triangle's plane (Van Oosterom and Strackee 1983).
double solid_angle(Vec3d a, Vec3d b, Vec3d c);

class WindingNumbers {
 public:
  /// Moments of every node of `tree`, a BVH over mesh's triangles (each triangle once).
  WindingNumbers(const Mesh& mesh, const Bvh2& tree);

  /// The winding number at p, nodes beyond beta radii expanded (+inf: the exact sum). The
  /// error falls as about beta^-3: Barill et al. use 2.
  double at(Vec3d p, double beta) const;

 private:
  struct Moments {
    Vec3d centre;       // area-weighted centroid of the node's triangles
    double radius2;     // squared bound on the distance from centre to any vertex below
    Vec3d area_vector;  // sum of the triangles' normal times area
    // Over the triangles, of their normal times area N_i and position q relative to centre:
    double spread[9];   // sum_i N_i mean(q)^T, row-major (j, k)
    double second[18];  // sum_i N_i mean(q q^T), for each j the symmetric (k, l): 00 01 02 11 12 22
    std::uint32_t first = 0, count = 0;  // a leaf's non-degenerate triangles in triangles_
  };
  struct Triangle {
    Vec3d p0, p1, p2;
  };
  static double far_field(const Moments& m, Vec3d d);

  const Bvh2& tree_;
  std::vector<Moments> moments_;     // per node of tree_
  std::vector<Triangle> triangles_;  // leaf by leaf, in double: the exact sums read them in order
};

}  // namespace hitscan
