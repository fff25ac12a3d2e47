// Mesh construction: the input edge for geometry. Rejects what would corrupt a build (NaN or
// infinite coordinates, bad indices, empty meshes) and flags zero-area triangles, which stay.
#include <cmath>
#include <limits>
#include <memory>
#include <type_traits>

#include "geometry/vec.hpp"
#include "hitscan/error.hpp"
#include "hitscan/mesh.hpp"
#include "query/validate_input.hpp"

namespace hitscan {

namespace {

// Exact zero test of the cross product in double: float differences and their products are
// (nearly always) exact there, so rounding does not turn a collinear triangle into a sliver.
bool zero_area(Vec3f a, Vec3f b, Vec3f c) {
  const double ux = double(b.x) - a.x, uy = double(b.y) - a.y, uz = double(b.z) - a.z;
  const double vx = double(c.x) - a.x, vy = double(c.y) - a.y, vz = double(c.z) - a.z;
  return uy * vz - uz * vy == 0.0 && uz * vx - ux * vz == 0.0 && ux * vy - uy * vx == 0.0;
}

}  // namespace

template <typename Real, typename Index>
Mesh Mesh::from_arrays(const Real* vertices, std::size_t vertex_count, const Index* faces,
                       std::size_t face_count, const char* where) {
  const std::string at = std::string(where) + ": ";
  if (vertex_count == 0 || face_count == 0)
    throw Error(ErrorCode::empty_mesh, at + "the mesh has " + std::to_string(vertex_count) +
                                           " vertices and " + std::to_string(face_count) +
                                           " faces; expected at least one of each");
  if (vertex_count > std::numeric_limits<std::uint32_t>::max() ||
      face_count > std::size_t(std::numeric_limits<std::int32_t>::max()))
    throw Error(ErrorCode::invalid_shape,
                at + "the mesh is too large; expected under 2^32 vertices and 2^31 faces");

  auto data = std::make_shared<Data>();
  data->vertices.resize(vertex_count);
  for (std::size_t i = 0; i < vertex_count; ++i) {
    float c[3];
    for (int k = 0; k < 3; ++k) {
      const Real x = vertices[3 * i + k];
      c[k] = static_cast<float>(x);
      if (!std::isfinite(x) || !std::isfinite(c[k]))
        throw Error(ErrorCode::non_finite,
                    at + "vertices[" + std::to_string(i) + ", " + std::to_string(k) + "] = " +
                        format_number(double(x)) + "; expected a finite float32 coordinate");
    }
    data->vertices[i] = {c[0], c[1], c[2]};
  }

  data->faces.resize(face_count);
  for (std::size_t f = 0; f < face_count; ++f) {
    for (int k = 0; k < 3; ++k) {
      const Index idx = faces[3 * f + k];
      bool bad = false;
      if constexpr (std::is_signed_v<Index>) bad = idx < 0;
      bad = bad || static_cast<std::uint64_t>(idx) >= vertex_count;
      if (bad)
        throw Error(ErrorCode::index_out_of_range,
                    at + "faces[" + std::to_string(f) + ", " + std::to_string(k) + "] = " +
                        std::to_string(idx) + " but vertices has " + std::to_string(vertex_count) +
                        " rows; expected 0 <= index < " + std::to_string(vertex_count));
      data->faces[f][k] = static_cast<std::uint32_t>(idx);
    }
  }

  data->degenerate.resize(face_count);
  for (std::size_t f = 0; f < face_count; ++f) {
    const Face& fc = data->faces[f];
    const auto& v = data->vertices;
    data->degenerate[f] = zero_area(v[fc[0]], v[fc[1]], v[fc[2]]) ? 1 : 0;
  }
  data->bounds_min = data->bounds_max = data->vertices[0];
  for (const Vec3f& v : data->vertices) {
    data->bounds_min = min(data->bounds_min, v);
    data->bounds_max = max(data->bounds_max, v);
  }
  Mesh mesh;
  mesh.data_ = std::move(data);
  return mesh;
}

std::shared_ptr<const Mesh::Data> Mesh::empty() {
  static const std::shared_ptr<const Data> none = std::make_shared<const Data>();
  return none;
}

std::size_t Mesh::degenerate_count() const {
  std::size_t n = 0;
  for (std::uint8_t d : data_->degenerate) n += d;
  return n;
}

// The element types the bindings and C++ users pass.
template Mesh Mesh::from_arrays(const float*, std::size_t, const std::int32_t*, std::size_t, const char*);
template Mesh Mesh::from_arrays(const float*, std::size_t, const std::int64_t*, std::size_t, const char*);
template Mesh Mesh::from_arrays(const float*, std::size_t, const std::uint32_t*, std::size_t, const char*);
template Mesh Mesh::from_arrays(const double*, std::size_t, const std::int32_t*, std::size_t, const char*);
template Mesh Mesh::from_arrays(const double*, std::size_t, const std::int64_t*, std::size_t, const char*);
template Mesh Mesh::from_arrays(const double*, std::size_t, const std::uint32_t*, std::size_t, const char*);

}  // namespace hitscan
