// Accel::node_boxes() for every tree structure on every generator scene: depth-first order,
// children inside their parent (BVHs) or partitioning it (kd-tree: two halves at the split
// plane; octree: distinct octants), the root around every triangle, the counts of
// stats() (nodes, leaves, depth, references); structures without a tree refuse.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "expect_hits.hpp"
#include "hitscan/accel.hpp"
#include "hitscan/error.hpp"
#include "scenes.hpp"

namespace hitscan::test {
namespace {

const std::vector<Case>& cases() {
  static const std::vector<Case> c = generator_cases();
  return c;
}

std::vector<std::string> tree_structures() {
  std::vector<std::string> names;
  for (const std::string& s : structures())
    if (s.rfind("bvh2.", 0) == 0) names.push_back(s);
  for (const char* s : {"bvh4", "bvh8", "kdtree.sah", "octree"}) names.push_back(s);
  return names;
}

bool inside(const NodeBox& outer, const NodeBox& inner) {
  for (int a = 0; a < 3; ++a)
    if (!(outer.lower[a] <= inner.lower[a] && inner.upper[a] <= outer.upper[a])) return false;
  return true;
}

std::string text(const NodeBox& b) {
  std::string s = "[";
  for (int a = 0; a < 3; ++a) s += std::to_string(b.lower[a]) + (a < 2 ? ", " : "] .. [");
  for (int a = 0; a < 3; ++a) s += std::to_string(b.upper[a]) + (a < 2 ? ", " : "]");
  return s + " depth " + std::to_string(b.depth);
}

// The kd-tree's two children: the parent cut by one plane, left below it.
::testing::AssertionResult halves(const NodeBox& parent, const NodeBox& left,
                                  const NodeBox& right) {
  int cut = -1;
  for (int a = 0; a < 3; ++a) {
    if (left.lower[a] != parent.lower[a] || right.upper[a] != parent.upper[a])
      return ::testing::AssertionFailure() << "children " << text(left) << ", " << text(right)
                                           << " do not span " << text(parent);
    if (left.upper[a] == parent.upper[a] && right.lower[a] == parent.lower[a]) continue;
    if (cut >= 0 || left.upper[a] != right.lower[a])
      return ::testing::AssertionFailure() << "children " << text(left) << ", " << text(right)
                                           << " are not two halves of " << text(parent);
    cut = a;
  }
  if (cut < 0) return ::testing::AssertionFailure() << "no split plane in " << text(parent);
  return ::testing::AssertionSuccess();
}

// An octree child: octant c of the parent, with the builder's midpoint expression.
int octant(const NodeBox& parent, const NodeBox& child) {
  int c = 0;
  for (int a = 0; a < 3; ++a) {
    const float mid = 0.5f * (parent.lower[a] + parent.upper[a]);
    if (child.lower[a] == parent.lower[a] && child.upper[a] == mid) continue;
    if (child.lower[a] == mid && child.upper[a] == parent.upper[a]) {
      c |= 1 << a;
      continue;
    }
    return -1;
  }
  return c;
}

class NodeBoxes : public testing::TestWithParam<std::string> {};

TEST_P(NodeBoxes, TreeIsConsistentWithItsStats) {
  const std::string& name = GetParam();
  const bool kd = name == "kdtree.sah", octree = name == "octree", bvh = !kd && !octree;
  for (const Case& c : cases()) {
    for (std::uint32_t leaf : {1u, 4u}) {
      SCOPED_TRACE(c.scene.name + ", max_leaf_size " + std::to_string(leaf));
      const Mesh mesh = c.scene.mesh();
      BuildOptions options{name};
      options.max_leaf_size = leaf;
      const Accel accel = Accel::build(mesh, options);
      const AccelStats stats = accel.stats();
      const std::vector<NodeBox> boxes = accel.node_boxes();
      ASSERT_EQ(boxes.size(), stats.nodes);
      ASSERT_FALSE(boxes.empty());
      EXPECT_EQ(boxes[0].depth, 0u);

      // Depth first: each node's parent is the nearest earlier node one level up.
      std::vector<std::size_t> path;  // ancestors of the current node, root first
      std::vector<std::vector<std::size_t>> children(boxes.size());
      std::size_t leaves = 0, references = 0, max_depth = 0;
      for (std::size_t i = 0; i < boxes.size(); ++i) {
        const NodeBox& b = boxes[i];
        ASSERT_EQ(b.depth == 0, i == 0) << "node " << i;
        ASSERT_LE(b.depth, path.size()) << "node " << i << " skips a level";
        path.resize(b.depth);
        if (i > 0) {
          ASSERT_FALSE(boxes[path.back()].leaf) << "node " << i << " under a leaf";
          children[path.back()].push_back(i);
        }
        path.push_back(i);
        max_depth = std::max<std::size_t>(max_depth, b.depth);
        if (b.leaf) ++leaves, references += b.primitives;
        else EXPECT_EQ(b.primitives, 0u) << "inner node " << i;
      }
      EXPECT_EQ(leaves, stats.leaves);
      EXPECT_EQ(max_depth + 1, stats.depth);
      EXPECT_EQ(double(references),
                std::round(stats.extra.at("references_per_triangle") * double(stats.triangles)));

      for (std::size_t i = 0; i < boxes.size(); ++i) {
        const std::vector<std::size_t>& kids = children[i];
        if (boxes[i].leaf) continue;
        ASSERT_FALSE(kids.empty()) << "inner node " << i << " without children";
        if (bvh) {
          for (std::size_t k : kids)
            EXPECT_TRUE(inside(boxes[i], boxes[k]))
                << "node " << k << " " << text(boxes[k]) << " outside its parent "
                << text(boxes[i]);
        } else if (kd) {
          ASSERT_EQ(kids.size(), 2u) << "kd node " << i;
          EXPECT_TRUE(halves(boxes[i], boxes[kids[0]], boxes[kids[1]])) << "kd node " << i;
        } else {
          int previous = -1;
          for (std::size_t k : kids) {
            const int o = octant(boxes[i], boxes[k]);
            EXPECT_GT(o, previous) << "node " << k << " " << text(boxes[k])
                                   << " is not a new octant of " << text(boxes[i]);
            previous = std::max(previous, o);
          }
        }
      }

      // The root holds every triangle; the kd-tree's root is the non-degenerate ones' box.
      NodeBox tri;
      for (std::size_t f = 0; f < mesh.triangle_count(); ++f) {
        if (kd && mesh.is_degenerate(f)) continue;
        for (int a = 0; a < 3; ++a) tri.lower[a] = INFINITY, tri.upper[a] = -INFINITY;
        for (std::uint32_t v : mesh.faces()[f])
          for (int a = 0; a < 3; ++a) {
            tri.lower[a] = std::min(tri.lower[a], mesh.vertices()[v][a]);
            tri.upper[a] = std::max(tri.upper[a], mesh.vertices()[v][a]);
          }
        ASSERT_TRUE(inside(boxes[0], tri)) << "triangle " << f << " outside the root "
                                           << text(boxes[0]);
      }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Trees, NodeBoxes, testing::ValuesIn(tree_structures()),
                         structure_test_name);

TEST(NodeBoxes, StructuresWithoutATreeRefuseNamingThemselves) {
  const Mesh mesh = cases().front().scene.mesh();
  for (const char* name : {"naive", "dacrt", "dacrt.sampled"}) {
    const Accel accel = Accel::build(mesh, {name});
    try {
      (void)accel.node_boxes();
      ADD_FAILURE() << name << " returned boxes";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(std::string("'") + name + "'"), std::string::npos)
          << e.what();
    }
  }
}

}  // namespace
}  // namespace hitscan::test
