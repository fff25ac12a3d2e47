#include "metrics/tree_quality.hpp"

#include "parallel/interrupt.hpp"

#include <algorithm>
#include <cmath>

namespace hitscan {

namespace {

double triangle_area(const Triangle& t) {
  const double ux = double(t.p1.x) - t.p0.x, uy = double(t.p1.y) - t.p0.y, uz = double(t.p1.z) - t.p0.z;
  const double vx = double(t.p2.x) - t.p0.x, vy = double(t.p2.y) - t.p0.y, vz = double(t.p2.z) - t.p0.z;
  const double cx = uy * vz - uz * vy, cy = uz * vx - ux * vz, cz = ux * vy - uy * vx;
  const double a = 0.5 * std::sqrt(cx * cx + cy * cy + cz * cz);
  return std::isnan(a) ? 0.0 : a;  // NaN vertices: a degenerate triangle
}

}  // namespace

double expected_node_visits(const Bvh2& bvh) {
  if (bvh.nodes.empty()) return 0.0;
  const double root = bvh.nodes[0].box.precise_half_area();
  if (!(root > 0)) return double(bvh.nodes.size());
  double sum = 0;
  for (const Bvh2Node& n : bvh.nodes) sum += n.box.precise_half_area();
  return sum / root;
}

namespace {

struct P3 {
  double x[3];
};

// Keeps the part of a convex polygon on one side of the plane x[axis] = bound.
int clip(const P3* in, int n, P3* out, int axis, double bound, bool keep_below) {
  int m = 0;
  for (int i = 0; i < n; ++i) {
    const P3& a = in[i];
    const P3& b = in[(i + 1) % n];
    const double da = keep_below ? bound - a.x[axis] : a.x[axis] - bound;
    const double db = keep_below ? bound - b.x[axis] : b.x[axis] - bound;
    if (da >= 0) out[m++] = a;
    if ((da >= 0) != (db >= 0)) {
      const double s = da / (da - db);
      P3 p;
      for (int k = 0; k < 3; ++k) p.x[k] = a.x[k] + s * (b.x[k] - a.x[k]);
      p.x[axis] = bound;
      out[m++] = p;
    }
  }
  return m;
}

double polygon_area(const P3* p, int n) {
  double c[3] = {0, 0, 0};
  for (int i = 1; i + 1 < n; ++i) {
    double u[3], v[3];
    for (int k = 0; k < 3; ++k) u[k] = p[i].x[k] - p[0].x[k], v[k] = p[i + 1].x[k] - p[0].x[k];
    c[0] += u[1] * v[2] - u[2] * v[1];
    c[1] += u[2] * v[0] - u[0] * v[2];
    c[2] += u[0] * v[1] - u[1] * v[0];
  }
  return 0.5 * std::sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
}

}  // namespace

double clipped_area(const Triangle& tri, const Aabb& box) {
  P3 a[9], b[9];
  int n = 3;
  const Vec3f* v[3] = {&tri.p0, &tri.p1, &tri.p2};
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k) a[i].x[k] = (*v[i])[k];
  for (int axis = 0; axis < 3 && n > 0; ++axis) {
    n = clip(a, n, b, axis, box.lo[axis], false);
    n = clip(b, n, a, axis, box.hi[axis], true);
  }
  return n >= 3 ? polygon_area(a, n) : 0.0;
}

double end_point_overlap(const Bvh2& bvh, std::span<const Triangle> leaf_tris,
                         const SahCosts& costs, ThreadPool& pool, unsigned threads,
                         Interrupt* interrupt) {
  if (bvh.nodes.empty()) return 0.0;
  // Range of prim_ids positions below each node (children follow their parent, so a reverse
  // pass sees children first).
  const std::size_t count = bvh.nodes.size();
  std::vector<std::uint32_t> lo(count), hi(count);
  for (std::size_t i = count; i-- > 0;) {
    const Bvh2Node& n = bvh.nodes[i];
    if (n.is_leaf()) {
      lo[i] = n.index, hi[i] = n.index + n.count;
    } else {
      lo[i] = std::min(lo[i + 1], lo[n.index]);
      hi[i] = std::max(hi[i + 1], hi[n.index]);
    }
  }
  // A spatial-split tree references a triangle from several leaves: EPO counts each triangle
  // once, and a node "has it below" when any of its references is. positions[at[p], at[p+1])
  // lists the prim_ids positions of prim p.
  std::uint32_t prims = 0;
  for (std::uint32_t p : bvh.prim_ids) prims = std::max(prims, p + 1);
  std::vector<std::uint32_t> at(std::size_t(prims) + 1, 0), positions(bvh.prim_ids.size());
  for (std::uint32_t p : bvh.prim_ids) ++at[p + 1];
  for (std::size_t p = 0; p < prims; ++p) at[p + 1] += at[p];
  {
    std::vector<std::uint32_t> next(at.begin(), at.end() - 1);
    for (std::uint32_t k = 0; k < bvh.prim_ids.size(); ++k) positions[next[bvh.prim_ids[k]]++] = k;
  }
  std::vector<double> area(prims, 0.0);
  double total_area = 0;
  for (std::size_t p = 0; p < prims; ++p) {
    if (at[p] == at[p + 1]) continue;
    area[p] = triangle_area(leaf_tris[positions[at[p]]]);
    total_area += area[p];
  }
  if (!(total_area > 0)) return 0.0;

  constexpr std::size_t grain = 1024;
  const std::size_t chunks = (std::size_t(prims) + grain - 1) / grain;
  std::vector<double> partial(chunks, 0.0);
  const InterruptCheck check(interrupt, "stats()");
  pool.parallel_for(chunks, 1, threads, [&](std::size_t c0, std::size_t c1) {
    std::vector<std::uint32_t> stack;
    for (std::size_t c = c0; c < c1 && !check.stopped(); ++c) {
      double sum = 0;
      for (std::size_t p = c * grain; p < std::min<std::size_t>(prims, (c + 1) * grain); ++p) {
        if (area[p] == 0) continue;
        const Triangle& tri = leaf_tris[positions[at[p]]];
        stack.assign(1, 0u);
        while (!stack.empty()) {
          const std::uint32_t i = stack.back();
          stack.pop_back();
          const Bvh2Node& n = bvh.nodes[i];
          bool below = false;
          for (std::uint32_t j = at[p]; j < at[p + 1] && !below; ++j)
            below = lo[i] <= positions[j] && positions[j] < hi[i];
          if (!below) {
            // Children boxes lie inside this one: nothing of the triangle there either.
            const double inside = clipped_area(tri, n.box);
            if (inside == 0) continue;
            sum += inside * (n.is_leaf() ? costs.triangle * n.count : costs.node);
          }
          if (!n.is_leaf()) {
            stack.push_back(i + 1);
            stack.push_back(n.index);
          }
        }
      }
      partial[c] = sum;
    }
  });
  check.check();
  double sum = 0;
  for (double p : partial) sum += p;  // in chunk order: the same figure for any thread count
  return sum / total_area;
}

template <int N>
WideQuality wide_quality(const BvhN<N>& bvh, const SahCosts& costs) {
  WideQuality q;
  if (bvh.nodes.empty()) return q;
  const double root = bvh.root_box.precise_half_area();
  // Degenerate (flat or point) root box: every ray that reaches it enters everything.
  const auto weight = [&](const Aabb& b) { return root > 0 ? b.precise_half_area() / root : 1.0; };
  double inner = 1, leaves = 0, tris = 0, lanes = 0;
  std::size_t leaf_count = 0, depth_sum = 0;
  std::vector<std::pair<std::uint32_t, std::size_t>> stack{{0u, 1u}};
  while (!stack.empty()) {
    const auto [i, d] = stack.back();
    stack.pop_back();
    const WideNode<N>& n = bvh.nodes[i];
    q.shape.max_depth = std::max(q.shape.max_depth, d);
    for (int k = 0; k < N; ++k) {
      if (!n.used(k)) continue;
      const double w = weight(n.box(k));
      if (n.blocks[k] == 0) {
        inner += w;
        stack.push_back({n.child[k], d + 1});
        continue;
      }
      std::size_t count = 0;
      for (std::uint32_t b = n.child[k]; b < n.child[k] + n.blocks[k]; ++b)
        for (std::uint32_t id : bvh.blocks[b].id) count += id != wide_padding_id;
      leaves += w, tris += w * double(count), lanes += 4.0 * n.blocks[k];
      ++leaf_count, depth_sum += d + 1;
      q.shape.max_depth = std::max(q.shape.max_depth, d + 1);
      if (q.shape.leaf_size_histogram.size() <= count) q.shape.leaf_size_histogram.resize(count + 1);
      ++q.shape.leaf_size_histogram[count];
      q.block_fill += double(count);
    }
  }
  q.block_fill = lanes > 0 ? q.block_fill / lanes : 0.0;
  q.shape.average_leaf_depth = leaf_count ? double(depth_sum) / double(leaf_count) : 0.0;
  q.sah_cost = costs.node * inner + costs.triangle * tris;
  q.expected_node_visits = inner + leaves;
  q.expected_triangle_tests = tris;
  return q;
}
template WideQuality wide_quality<4>(const BvhN<4>&, const SahCosts&);
template WideQuality wide_quality<8>(const BvhN<8>&, const SahCosts&);

TreeShape tree_shape(const Bvh2& bvh) {
  TreeShape shape;
  if (bvh.nodes.empty()) return shape;
  std::vector<std::pair<std::uint32_t, std::size_t>> stack{{0u, 1u}};
  std::size_t leaves = 0, depth_sum = 0;
  while (!stack.empty()) {
    const auto [i, d] = stack.back();
    stack.pop_back();
    const Bvh2Node& n = bvh.nodes[i];
    shape.max_depth = std::max(shape.max_depth, d);
    if (n.is_leaf()) {
      ++leaves, depth_sum += d;
      if (shape.leaf_size_histogram.size() <= n.count) shape.leaf_size_histogram.resize(n.count + 1);
      ++shape.leaf_size_histogram[n.count];
    } else {
      stack.push_back({i + 1, d + 1});
      stack.push_back({n.index, d + 1});
    }
  }
  shape.average_leaf_depth = double(depth_sum) / double(leaves);
  return shape;
}

}  // namespace hitscan
