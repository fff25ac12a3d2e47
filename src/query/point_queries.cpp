#include "query/point_queries.hpp"

#include <algorithm>
#include <cstring>

#include "query/bvh2_structure.hpp"

namespace hitscan {

namespace {

std::uint64_t edge_key(std::uint32_t a, std::uint32_t b) {
  return a < b ? (std::uint64_t(a) << 32 | b) : (std::uint64_t(b) << 32 | a);
}

struct PositionHash {
  std::size_t operator()(const Vec3f& p) const {
    std::uint32_t bits[3];
    std::memcpy(bits, &p, sizeof bits);
    return std::size_t(bits[0]) * 0x9E3779B97F4A7C15ull ^ std::size_t(bits[1]) * 0xC2B2AE3D27D4EB4Full ^
           std::size_t(bits[2]) * 0x165667B19E3779F9ull;
  }
};
struct SamePosition {
  bool operator()(const Vec3f& a, const Vec3f& b) const {
    return a.x == b.x && a.y == b.y && a.z == b.z;
  }
};

/// Squared distances from p to the box: to its nearest point, and to its farthest corner
/// (the scale of the rounding in the distances of the triangles inside it).
void box_distances(Vec3d p, const Aabb& box, double& nearest2, double& farthest2) {
  nearest2 = farthest2 = 0;
  const double q[3] = {p.x, p.y, p.z};
  for (int a = 0; a < 3; ++a) {
    const double lo = box.lo[a], hi = box.hi[a];
    const double below = lo - q[a], above = q[a] - hi;
    const double out = below > 0 ? below : (above > 0 ? above : 0.0);
    const double far = std::max(std::abs(q[a] - lo), std::abs(q[a] - hi));
    nearest2 += out * out, farthest2 += far * far;
  }
}

/// A box holds nothing closer than best2 when even its nearest point lies beyond it by more
/// than the rounding of a triangle's distance inside it (relative 1e-12 of the box's reach).
bool beyond(double nearest2, double farthest2, double best2) {
  return nearest2 - best2 > 1e-12 * farthest2;
}

}  // namespace

PointQueries::PointQueries(const Mesh& mesh, ThreadPool& pool) : mesh_(mesh) {
  BuildOptions options;
  options.max_leaf_size = 4;
  tree_ = build_bvh2("bvh2.binned", mesh, options, pool);
  winding_.emplace(mesh, tree_);

  const auto verts = mesh.vertices();
  const auto faces = mesh.faces();
  // Vertices at the same position are one vertex of the surface, whatever their indices.
  std::unordered_map<Vec3f, std::uint32_t, PositionHash, SamePosition> first_at;
  weld_.resize(verts.size());
  for (std::uint32_t i = 0; i < verts.size(); ++i)
    weld_[i] = first_at.emplace(verts[i], i).first->second;
  vertex_normal_.assign(verts.size(), Vec3d{});
  face_normal_.assign(faces.size(), Vec3d{});

  struct EdgeUse {
    std::uint32_t faces = 0;
    int balance = 0;  // +1 per face running it from the lower welded id, -1 the other way
  };
  std::unordered_map<std::uint64_t, EdgeUse> uses;
  double volume6 = 0;
  for (std::size_t f = 0; f < faces.size(); ++f) {
    if (mesh.is_degenerate(f)) continue;  // never hit, never closest, no part of the surface
    const std::uint32_t w[3] = {weld_[faces[f][0]], weld_[faces[f][1]], weld_[faces[f][2]]};
    const Vec3d p[3] = {to_double(verts[w[0]]), to_double(verts[w[1]]), to_double(verts[w[2]])};
    const Vec3d n = cross(p[1] - p[0], p[2] - p[0]);
    const double len = length(n);
    if (!(len > 0)) continue;  // zero area in double after all
    face_normal_[f] = n * (1.0 / len);
    volume6 += dot(p[0], cross(p[1], p[2]));
    for (int k = 0; k < 3; ++k) {
      // The angle at corner k weights this face in the vertex's normal.
      const Vec3d e1 = p[(k + 1) % 3] - p[k], e2 = p[(k + 2) % 3] - p[k];
      const double angle = std::atan2(length(cross(e1, e2)), dot(e1, e2));
      vertex_normal_[w[k]] = vertex_normal_[w[k]] + face_normal_[f] * angle;
      const std::uint32_t a = w[k], b = w[(k + 1) % 3];
      EdgeUse& use = uses[edge_key(a, b)];
      ++use.faces;
      use.balance += a < b ? 1 : -1;
      Vec3d& en = edge_normal_[edge_key(a, b)];
      en = en + face_normal_[f];
    }
  }
  for (const auto& [key, use] : uses) {
    if (use.faces == 1) ++topology_.boundary_edges;
    else if (use.faces > 2) ++topology_.non_manifold_edges;
    else if (use.balance != 0) ++topology_.misoriented_edges;
  }
  topology_.volume = volume6 / 6.0;
  orientation_ = topology_.volume < 0 ? -1.0 : 1.0;
}

ClosestPoint PointQueries::closest(Vec3d p, double max_distance2) const {
  ClosestPoint best;
  double best2 = max_distance2;
  if (tree_.nodes.empty()) return best;
  const auto verts = mesh_.vertices();
  const auto faces = mesh_.faces();
  struct Entry {
    std::uint32_t node;
    double nearest2, farthest2;
  };
  Entry stack[bvh2_max_depth + 1];
  std::size_t top = 0;
  Entry current{0, 0, 0};
  box_distances(p, tree_.nodes[0].box, current.nearest2, current.farthest2);
  if (beyond(current.nearest2, current.farthest2, best2)) return best;
  for (;;) {
    const Bvh2Node& n = tree_.nodes[current.node];
    if (n.is_leaf()) {
      for (std::uint32_t k = n.index; k < n.index + n.count; ++k) {
        const std::uint32_t prim = tree_.prim_ids[k];
        if (mesh_.is_degenerate(prim)) continue;
        const auto& f = faces[prim];
        const ClosestOnTriangle c = closest_on_triangle(p, to_double(verts[f[0]]),
                                                        to_double(verts[f[1]]), to_double(verts[f[2]]));
        if (c.distance2 < best2 || (c.distance2 == best2 && prim < best.prim)) {
          best.prim = prim, best.on = c;
          best2 = c.distance2;
        }
      }
    } else {
      Entry left{current.node + 1, 0, 0}, right{n.index, 0, 0};
      box_distances(p, tree_.nodes[left.node].box, left.nearest2, left.farthest2);
      box_distances(p, tree_.nodes[right.node].box, right.nearest2, right.farthest2);
      const bool go_left = !beyond(left.nearest2, left.farthest2, best2);
      const bool go_right = !beyond(right.nearest2, right.farthest2, best2);
      if (go_left && go_right) {
        const bool left_first = left.nearest2 <= right.nearest2;
        stack[top++] = left_first ? right : left;
        current = left_first ? left : right;
        continue;
      }
      if (go_left || go_right) {
        current = go_left ? left : right;
        continue;
      }
    }
    for (;;) {
      if (top == 0) return best;
      current = stack[--top];
      if (!beyond(current.nearest2, current.farthest2, best2)) break;
    }
  }
}

Vec3d PointQueries::edge_normal(std::uint32_t a, std::uint32_t b) const {
  const auto it = edge_normal_.find(edge_key(a, b));
  return it == edge_normal_.end() ? Vec3d{} : it->second;
}

int PointQueries::side(Vec3d p, const ClosestPoint& c) const {
  const auto& f = mesh_.faces()[c.prim];
  const TriangleFeature& feature = c.on.feature;
  Vec3d normal;
  switch (feature.kind) {
    case TriangleFeature::face: normal = face_normal_[c.prim]; break;
    case TriangleFeature::edge: normal = edge_normal(weld_[f[feature.a]], weld_[f[feature.b]]); break;
    case TriangleFeature::vertex: normal = vertex_normal_[weld_[f[feature.a]]]; break;
  }
  const double s = dot(p - c.on.point, normal) * orientation_;
  return s > 0 ? 1 : (s < 0 ? -1 : 0);
}

}  // namespace hitscan
