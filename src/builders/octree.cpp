#include "builders/octree.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "geometry/triangle_box.hpp"
#include "hitscan/error.hpp"
#include "parallel/interrupt.hpp"

namespace hitscan {

namespace {

Aabb triangle_box(const Triangle& t) {
  Aabb b;
  b.extend(t.p0);
  b.extend(t.p1);
  b.extend(t.p2);
  return b;
}

float max_abs(Vec3f v) { return std::max({std::abs(v.x), std::abs(v.y), std::abs(v.z)}); }

class OctreeBuilder {
 public:
  OctreeBuilder(std::span<const Triangle> tris, const OctreeConfig& config, Octree& out)
      : tris_(tris), config_(config), out_(out) {
    boxes_.resize(tris.size());
    for (std::size_t i = 0; i < tris.size(); ++i) boxes_[i] = triangle_box(tris[i]);
  }

  void build() {
    std::vector<std::uint32_t> ids;
    Aabb bounds;
    for (std::size_t i = 0; i < tris_.size(); ++i) {
      if (std::isnan(tris_[i].p0.x)) continue;  // degenerate: never hit, not stored
      ids.push_back(static_cast<std::uint32_t>(i));
      bounds.extend(boxes_[i]);
    }
    if (!config_.cover.empty()) bounds.extend(config_.cover);
    out_.nodes.assign(1, OctreeNode{});
    if (ids.empty()) {  // nothing to find: a unit cube holding an empty leaf
      out_.root = {{-1, -1, -1}, {1, 1, 1}};
      out_.nodes[0].info = OctreeNode::leaf_flag;
      return;
    }
    // A non-degenerate triangle has extent along two axes at least, so side > 0.
    const Vec3f centre = bounds.centroid(), ext = bounds.extent();
    const float side = std::max({ext.x, ext.y, ext.z});
    const float half = 0.5f * side * (1.0f + 0x1p-8f);
    out_.root = {centre - Vec3f{half, half, half}, centre + Vec3f{half, half, half}};
    out_.root.extend(bounds);  // in case rounding of the centre ate the margin
    // The pad covers the kernel's float error on plane crossings (relative to the distances
    // involved, a few 2^-24 of them) and the triangle test's (a few ulps of the coordinates).
    out_.pad = std::max(0x1p-18f * 2.0f * half,
                        0x1p-19f * std::max(max_abs(out_.root.lo), max_abs(out_.root.hi)));
    root_volume_ = out_.root.volume();
    build_node(0, out_.root, ids, 1);
    interrupt_.finish();
  }

 private:
  // Release builds check the limits of the layout too: past them the tree would be corrupt.
  [[noreturn]] static void too_large(const char* what) {
    throw Error(ErrorCode::unsupported, std::string("build(): octree over this mesh needs ") +
                                            what + "; use a BVH (bvh8)");
  }

  void make_leaf(std::uint32_t node, const std::vector<std::uint32_t>& ids) {
    if (out_.prim_ids.size() + ids.size() > config_.max_indices)
      too_large("more than 2^32 - 1 triangle references (32-bit indices)");
    out_.nodes[node].index = static_cast<std::uint32_t>(out_.prim_ids.size());
    out_.nodes[node].info = OctreeNode::leaf_flag | static_cast<std::uint32_t>(ids.size());
    out_.prim_ids.insert(out_.prim_ids.end(), ids.begin(), ids.end());
  }

  void build_node(std::uint32_t node, const Aabb& cell, std::vector<std::uint32_t>& ids,
                  std::uint32_t depth) {
    const float pad = out_.pad;
    const Vec3f ext = cell.extent();
    const bool checked = ids.size() >= interrupt_node_size;
    if (checked) interrupt_.check();
    if (ids.size() <= config_.max_leaf_size || depth >= config_.max_depth ||
        std::min({ext.x, ext.y, ext.z}) < 8.0f * pad) {
      if (checked) credit(cell);
      return make_leaf(node, ids);
    }

    std::array<std::vector<std::uint32_t>, 8> kids;
    std::array<Aabb, 8> grown;  // the children's reference boxes
    for (int c = 0; c < 8; ++c) grown[c] = out_.reference_box(octree_child_box(cell, c));
    const Vec3f mid{octree_mid(cell.lo.x, cell.hi.x), octree_mid(cell.lo.y, cell.hi.y),
                    octree_mid(cell.lo.z, cell.hi.z)};
    for (const std::uint32_t id : ids) {
      const Aabb& b = boxes_[id];
      // Per axis, which halves the triangle's box reaches (the grown halves overlap by 2 pad).
      unsigned halves[3];
      for (int a = 0; a < 3; ++a)
        halves[a] = (b.lo[a] <= mid[a] + pad ? 1u : 0u) | (b.hi[a] >= mid[a] - pad ? 2u : 0u);
      const bool single = std::has_single_bit(halves[0]) && std::has_single_bit(halves[1]) &&
                          std::has_single_bit(halves[2]);
      for (int c = 0; c < 8; ++c) {
        if (!(halves[0] >> (c & 1) & 1) || !(halves[1] >> (c >> 1 & 1) & 1) ||
            !(halves[2] >> (c >> 2 & 1) & 1))
          continue;
        // One candidate: the triangle meets this cell's reference box, so it meets the
        // child's. Several: the box inside one child's settles it; else the exact test.
        if (single || grown[c].contains(b) || triangle_overlaps_box(tris_[id], grown[c]))
          kids[c].push_back(id);
      }
    }
    std::size_t largest = 0, total = 0;
    unsigned mask = 0;
    for (int c = 0; c < 8; ++c) {
      largest = std::max(largest, kids[c].size());
      total += kids[c].size();
      if (!kids[c].empty()) mask |= 1u << c;
    }
    // No child is smaller, and copies were made: cutting further only multiplies references.
    if (largest == ids.size() && total > ids.size()) {
      if (checked) credit(cell);
      return make_leaf(node, ids);
    }
    // The children must save a line through this cell a quarter of the leaf's work (each
    // child's area is a quarter of the cell's). Smaller gains come from triangles larger than
    // the cell, overlapping each other: every cut copies most of them to 4 children again
    // and again, for little less work per level, down to the depth limit.
    const double split_cost = 0.25 * (double(config_.traversal_cost) * std::popcount(mask) +
                                      double(config_.intersection_cost) * double(total));
    if (split_cost >= 0.75 * double(config_.intersection_cost) * double(ids.size())) {
      if (checked) credit(cell);
      return make_leaf(node, ids);
    }
    if (checked)  // the children no check will see again, the empty ones included
      for (int c = 0; c < 8; ++c)
        if (kids[c].size() < interrupt_node_size) credit(octree_child_box(cell, c));

    std::vector<std::uint32_t>().swap(ids);  // free the parent's list before recursing
    if (out_.nodes.size() + 8 > config_.max_indices)
      too_large("more than 2^32 - 1 nodes (32-bit indices)");
    const auto first = static_cast<std::uint32_t>(out_.nodes.size());
    out_.nodes.resize(first + std::popcount(mask));
    out_.nodes[node].index = first;
    out_.nodes[node].info = mask;
    std::uint32_t slot = first;
    for (int c = 0; c < 8; ++c) {
      if (kids[c].empty()) continue;
      build_node(slot++, octree_child_box(cell, c), kids[c], depth + 1);
    }
  }

  // Progress counts space, as for the kd-tree: a cell's children partition its volume.
  void credit(const Aabb& cell) const {
    if (root_volume_ > 0) interrupt_.done(cell.volume() / root_volume_);
  }

  std::span<const Triangle> tris_;
  OctreeConfig config_;
  const InterruptCheck interrupt_{config_.interrupt, "build()", "octree", 1.0};
  Octree& out_;
  std::vector<Aabb> boxes_;
  double root_volume_ = 0;
};

}  // namespace

Octree build_octree(std::span<const Triangle> tris, const OctreeConfig& config) {
  HITSCAN_ASSERT(config.max_leaf_size >= 1);
  HITSCAN_ASSERT(config.max_depth >= 1 && config.max_depth <= octree_max_depth);
  Octree out;
  OctreeBuilder(tris, config, out).build();
  return out;
}

}  // namespace hitscan
