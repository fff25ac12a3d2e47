// What builders see of a primitive: its box, centroid and id. Nothing else of the mesh.
#pragma once

#include <cstdint>
#include <vector>

#include "geometry/aabb.hpp"
#include "geometry/triangle.hpp"

namespace hitscan {

struct PrimRef {
  Aabb box;
  Vec3f centroid;
  std::uint32_t id;
};

/// Boxes of the mesh's triangles (degenerate ones included: they are stored, never hit).
inline std::vector<Aabb> triangle_boxes(const Mesh& mesh) {
  std::vector<Aabb> boxes(mesh.triangle_count());
  const auto verts = mesh.vertices();
  const auto faces = mesh.faces();
  for (std::size_t i = 0; i < boxes.size(); ++i)
    for (std::uint32_t v : faces[i]) boxes[i].extend(verts[v]);
  return boxes;
}

/// The refs of the mesh's triangles straight from its faces, in one pass: the same refs as
/// make_prim_refs(triangle_boxes(mesh)) without the array of boxes in between.
inline std::vector<PrimRef> make_prim_refs(const Mesh& mesh) {
  std::vector<PrimRef> refs(mesh.triangle_count());
  const auto verts = mesh.vertices();
  const auto faces = mesh.faces();
  for (std::size_t i = 0; i < refs.size(); ++i) {
    Aabb box;
    for (std::uint32_t v : faces[i]) box.extend(verts[v]);
    refs[i] = {box, box.centroid(), static_cast<std::uint32_t>(i)};
  }
  return refs;
}

inline std::vector<PrimRef> make_prim_refs(const std::vector<Aabb>& boxes) {
  std::vector<PrimRef> refs(boxes.size());
  for (std::size_t i = 0; i < boxes.size(); ++i)
    refs[i] = {boxes[i], boxes[i].centroid(), static_cast<std::uint32_t>(i)};
  return refs;
}

}  // namespace hitscan
