// An owning, validated, immutable triangle mesh. Construction is the input edge: it rejects NaN
// or infinite coordinates, out-of-range or negative indices and empty meshes with a
// hitscan::Error, and keeps degenerate (zero-area) triangles, which are legal and are never hit.
// Copies share the arrays (nothing can change them), so handing a mesh to Accel::build costs no
// memory: a build's memory check (query/memory_check.hpp) runs before anything is allocated.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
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

  std::span<const Vec3f> vertices() const { return data_->vertices; }
  std::span<const Face> faces() const { return data_->faces; }
  std::size_t triangle_count() const { return data_->faces.size(); }
  /// True for a triangle whose area is exactly zero (computed in double precision).
  bool is_degenerate(std::size_t face) const { return data_->degenerate[face] != 0; }
  std::size_t degenerate_count() const;
  Vec3f bounds_min() const { return data_->bounds_min; }
  Vec3f bounds_max() const { return data_->bounds_max; }

 private:
  struct Data {
    std::vector<Vec3f> vertices;
    std::vector<Face> faces;
    std::vector<std::uint8_t> degenerate;
    Vec3f bounds_min, bounds_max;
  };
  static std::shared_ptr<const Data> empty();
  std::shared_ptr<const Data> data_ = empty();
};

}  // namespace hitscan
