// An owning, validated triangle mesh. Construction is the input edge: it rejects NaN or
// infinite coordinates, out-of-range or negative indices and empty meshes with a hitscan::Error,
// and keeps degenerate (zero-area) triangles, which are legal and are never hit.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "hitscan/types.hpp"

namespace hitscan {

class Mesh {
 public:
  using Face = std::array<std::uint32_t, 3>;

  /// vertices: vertex_count rows of (x, y, z); faces: face_count rows of 3 vertex indices.
  /// Coordinates are stored as float32; a float64 value that float32 cannot hold is rejected.
  /// `where` names the calling function in error messages.
  template <typename Real, typename Index>
  static Mesh from_arrays(const Real* vertices, std::size_t vertex_count, const Index* faces,
                          std::size_t face_count, const char* where = "hitscan::Mesh");

  std::span<const Vec3f> vertices() const { return vertices_; }
  std::span<const Face> faces() const { return faces_; }
  std::size_t triangle_count() const { return faces_.size(); }
  /// True for a triangle whose area is exactly zero (computed in double precision).
  bool is_degenerate(std::size_t face) const { return degenerate_[face] != 0; }
  std::size_t degenerate_count() const;
  Vec3f bounds_min() const { return bounds_min_; }
  Vec3f bounds_max() const { return bounds_max_; }

 private:
  std::vector<Vec3f> vertices_;
  std::vector<Face> faces_;
  std::vector<std::uint8_t> degenerate_;
  Vec3f bounds_min_, bounds_max_;
};

}  // namespace hitscan
