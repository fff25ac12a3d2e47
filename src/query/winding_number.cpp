#include "query/winding_number.hpp"

#include <algorithm>
#include <cmath>

namespace hitscan {

namespace {

constexpr double inv_four_pi = 0.25 / 3.14159265358979323846;
// The six entries of a symmetric 3x3 matrix, row by row from the diagonal: 00 01 02 11 12 22.
constexpr int sym[3][3] = {{0, 1, 2}, {1, 3, 4}, {2, 4, 5}};

}  // namespace

double solid_angle(Vec3d a, Vec3d b, Vec3d c) {
  const double la = length(a), lb = length(b), lc = length(c);
  const double numerator = dot(a, cross(b, c));
  const double denominator = la * lb * lc + dot(a, b) * lc + dot(a, c) * lb + dot(b, c) * la;
  return 2.0 * std::atan2(numerator, denominator);
}

WindingNumbers::WindingNumbers(const Mesh& mesh, const Bvh2& tree)
    : tree_(tree), moments_(tree.nodes.size()) {
  // Children follow their parent in the node array, so a backward pass meets every child
  // before its parent.
  std::vector<double> area(tree.nodes.size(), 0.0);
  std::vector<double> radius(tree.nodes.size(), 0.0);
  for (std::size_t i = tree.nodes.size(); i-- > 0;) {
    const Bvh2Node& n = tree.nodes[i];
    Moments& m = moments_[i];
    m = {};
    if (n.is_leaf()) {
      m.first = std::uint32_t(triangles_.size());
      Vec3d weighted;
      for (std::uint32_t k = n.index; k < n.index + n.count; ++k) {
        if (mesh.is_degenerate(tree.prim_ids[k])) continue;  // no part of the surface
        const auto& f = mesh.faces()[tree.prim_ids[k]];
        const auto verts = mesh.vertices();
        const Triangle t{to_double(verts[f[0]]), to_double(verts[f[1]]), to_double(verts[f[2]])};
        triangles_.push_back(t);
        const double a = length(cross(t.p1 - t.p0, t.p2 - t.p0)) * 0.5;
        area[i] += a;
        weighted = weighted + (t.p0 + t.p1 + t.p2) * (a / 3.0);
      }
      m.count = std::uint32_t(triangles_.size()) - m.first;
      m.centre = area[i] > 0 ? weighted * (1.0 / area[i]) : to_double(n.box.centroid());
      for (std::uint32_t k = m.first; k < m.first + m.count; ++k) {
        const Triangle& t = triangles_[k];
        const Vec3d av = cross(t.p1 - t.p0, t.p2 - t.p0) * 0.5;
        const Vec3d q[3] = {t.p0 - m.centre, t.p1 - m.centre, t.p2 - m.centre};
        const Vec3d sum = q[0] + q[1] + q[2];
        for (const Vec3d& c : q) radius[i] = std::max(radius[i], length(c));
        m.area_vector = m.area_vector + av;
        for (int j = 0; j < 3; ++j)
          for (int k2 = 0; k2 < 3; ++k2) {
            // Over the triangle: the mean of q is sum / 3, the mean of q q^T is
            // (sum_i q_i q_i^T + sum sum^T) / 12.
            m.spread[3 * j + k2] += (&av.x)[j] * (&sum.x)[k2] / 3.0;
            for (int l = k2; l < 3; ++l) {
              double second = (&sum.x)[k2] * (&sum.x)[l];
              for (const Vec3d& c : q) second += (&c.x)[k2] * (&c.x)[l];
              m.second[6 * j + sym[k2][l]] += (&av.x)[j] * second / 12.0;
            }
          }
      }
    } else {
      const std::size_t children[2] = {i + 1, n.index};
      area[i] = area[children[0]] + area[children[1]];
      Vec3d weighted;
      for (std::size_t child : children) weighted = weighted + moments_[child].centre * area[child];
      m.centre = area[i] > 0 ? weighted * (1.0 / area[i]) : to_double(n.box.centroid());
      // Each child's moments moved from its centre to the parent's, by t: q -> q + t.
      for (std::size_t child : children) {
        const Moments& cm = moments_[child];
        const Vec3d t = cm.centre - m.centre;
        const double* tv = &t.x;
        const double* nv = &cm.area_vector.x;
        radius[i] = std::max(radius[i], radius[child] + length(t));
        m.area_vector = m.area_vector + cm.area_vector;
        for (int j = 0; j < 3; ++j)
          for (int k2 = 0; k2 < 3; ++k2) {
            m.spread[3 * j + k2] += cm.spread[3 * j + k2] + nv[j] * tv[k2];
            for (int l = k2; l < 3; ++l)
              m.second[6 * j + sym[k2][l]] +=
                  cm.second[6 * j + sym[k2][l]] + cm.spread[3 * j + k2] * tv[l] +
                  cm.spread[3 * j + l] * tv[k2] + nv[j] * tv[k2] * tv[l];
          }
      }
    }
    // Of two bounds on the distance to the farthest vertex below, the tighter: through the
    // children's radii, or to the farthest corner of the box.
    double corner2 = 0;
    for (int a = 0; a < 3; ++a) {
      const double below = (&m.centre.x)[a] - n.box.lo[a];
      const double above = n.box.hi[a] - (&m.centre.x)[a];
      corner2 += std::max(below * below, above * above);
    }
    radius[i] = std::min(radius[i], std::sqrt(corner2));
    m.radius2 = radius[i] * radius[i];
  }
}

double WindingNumbers::far_field(const Moments& m, Vec3d d) {
  // The solid angle of the node's surface, seen from -d relative to its centre, as the
  // Taylor expansion of K(x) = x / |x|^3 (the solid angle's kernel) around d, to second
  // order: K(d) . N + dK(d) : spread + d2K(d) : second / 2.
  const double r2 = dot(d, d);
  const double inv_r2 = 1.0 / r2;
  const double inv_r3 = inv_r2 / std::sqrt(r2);
  const double* dv = &d.x;
  const double* s = m.spread;
  // dK_jk = (delta_jk - 3 d_j d_k / r^2) / r^3
  double dk_spread = s[0] + s[4] + s[8];
  double dsd = 0;
  for (int j = 0; j < 3; ++j)
    for (int k = 0; k < 3; ++k) dsd += dv[j] * s[3 * j + k] * dv[k];
  dk_spread -= 3.0 * dsd * inv_r2;
  // d2K_jkl = (-3 (delta_jk d_l + delta_jl d_k + delta_kl d_j) / r^2 + 15 d_j d_k d_l / r^4) / r^3
  double jjl = 0, jkk = 0, jkl = 0;
  for (int j = 0; j < 3; ++j) {
    const double* q = m.second + 6 * j;
    for (int l = 0; l < 3; ++l) jjl += q[sym[j][l]] * dv[l];
    jkk += dv[j] * (q[0] + q[3] + q[5]);
    for (int k = 0; k < 3; ++k)
      for (int l = 0; l < 3; ++l) jkl += dv[j] * dv[k] * dv[l] * q[sym[k][l]];
  }
  const double d2k_second = (-3.0 * (2.0 * jjl + jkk) + 15.0 * jkl * inv_r2) * inv_r2;
  return (dot(d, m.area_vector) + dk_spread + 0.5 * d2k_second) * inv_r3;
}

double WindingNumbers::at(Vec3d p, double beta) const {
  if (tree_.nodes.empty()) return 0.0;
  const double beta2 = beta * beta;
  double sum = 0;  // of solid angles
  std::uint32_t stack[2 * bvh2_max_depth + 2];
  std::size_t top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const std::uint32_t i = stack[--top];
    const Moments& m = moments_[i];
    const Vec3d d = m.centre - p;
    if (dot(d, d) > beta2 * m.radius2) {
      sum += far_field(m, d);
      continue;
    }
    const Bvh2Node& n = tree_.nodes[i];
    if (n.is_leaf()) {
      for (std::uint32_t k = m.first; k < m.first + m.count; ++k) {
        const Triangle& t = triangles_[k];
        sum += solid_angle(t.p0 - p, t.p1 - p, t.p2 - p);
      }
      continue;
    }
    stack[top++] = n.index;
    stack[top++] = i + 1;
  }
  return sum * inv_four_pi;
}

}  // namespace hitscan
