// Traversal of the flattened BVH2 (layouts/gpu_bvh2.hpp), written once for the GPU and the
// CPU: every function is HITSCAN_INLINE, which nvcc compiles as __host__ __device__, so the
// host tests run the very code of the CUDA kernels (src/cuda/) against naive.
//
// The loop is Aila and Laine's (2009) "while-while": an inner loop steps through inner nodes
// until the ray has a leaf to test, a second loop tests leaves, so that the threads of a warp
// wait at one place for each kind of work. Speculative traversal postpones the first leaf
// found and goes on down the tree until every lane of the warp has one (a warp vote), so that
// the leaf loop runs with more lanes busy; the vote is a parameter (the device's __any_sync;
// on the host a lone lane, or a warp whose other lanes are never ready). Both children's
// boxes are tested at their parent, the nearer is visited first, the farther pushed with its
// entry distance and skipped when popped beyond the closest hit so far (as traversal/bvh2.hpp).
// Same boxes, same triangle test and same culling as the CPU kernels: the same hits up to ties.
//
// Also the ray-sorting key (Garanzha and Loop 2010 sort secondary rays by a hash of origin
// and direction before tracing): here a 60-bit Morton code of the origin quantised in the
// scene box and the unit direction, 10 bits per dimension.
#pragma once

#include <cmath>
#include <cstdint>

#include "geometry/aabb.hpp"
#include "geometry/triangle.hpp"
#include "layouts/gpu_bvh2.hpp"
#include "traversal/hit_policy.hpp"

namespace hitscan {

/// Entries of the traversal stack: deep enough for every tree the builders make (depth <= 64,
/// one entry pushed per level at most).
inline constexpr int gpu_bvh2_stack_size = static_cast<int>(bvh2_max_depth);

/// KZ value for a dominant axis chosen at run time: the triangle's vertices are permuted so
/// that the test runs its KZ = 2 instance. On the GPU a warp's rays have different dominant
/// axes; the compile-time instances (KZ = 0, 1, 2) would run one after the other there.
inline constexpr int gpu_runtime_axis = -1;

/// The ray and the vertices of the test below in the coordinates (x[kx], x[ky], x[kz]).
HITSCAN_INLINE Vec3f permute_axes(Vec3f p, int kz) {
  return kz == 0 ? Vec3f{p.y, p.z, p.x} : kz == 1 ? Vec3f{p.z, p.x, p.y} : p;
}
HITSCAN_INLINE WatertightRay permute_axes(const WatertightRay& r) {
  WatertightRay p = r;  // sx, sy, sz already refer to kx, ky, kz
  p.org = permute_axes(r.org, r.kz);
  p.kz = 2;
  return p;
}

/// Node and triangle reads; the device provides its own (read-only cache loads).
struct GpuBvh2HostMemory {
  const GpuBvh2Node* nodes;
  const GpuTriangle* tris;
  HITSCAN_INLINE GpuBvh2Node node(std::int32_t i) const { return nodes[i]; }
  HITSCAN_INLINE GpuTriangle triangle(std::int32_t i) const { return tris[i]; }
};

/// Warp votes on the host. LaneVote: the ray is alone in its warp (speculation stops at the
/// first leaf). BusyWarpVote: the other lanes never have a leaf (speculation postpones a leaf
/// until the next one is found): the two extremes of what a real warp does.
struct LaneVote {
  HITSCAN_INLINE bool any(bool p) const { return p; }
};
struct BusyWarpVote {
  HITSCAN_INLINE bool any(bool) const { return true; }
};

/// Tests one triangle of a leaf. KZ: the ray's dominant axis, or gpu_runtime_axis with wr
/// already permuted by permute_axes.
template <typename Policy, int KZ, typename Counters>
HITSCAN_INLINE bool test_gpu_triangle(const WatertightRay& wr, int kz, const GpuTriangle& g,
                                      RayQuery& q, Counters& counters) {
  const std::uint32_t id = g.id & ~gpu_leaf_end;
  if constexpr (KZ == gpu_runtime_axis) {
    const Triangle tri{permute_axes(g.p0, kz), permute_axes(g.p1, kz), permute_axes(g.p2, kz)};
    return test_triangle<Policy, 2>(wr, tri, id, q, counters);
  } else {
    (void)kz;
    return test_triangle<Policy, KZ>(wr, Triangle{g.p0, g.p1, g.p2}, id, q, counters);
  }
}

/// Traces one ray; q receives the closest (ClosestHit) or first found (AnyHit) hit. wr must
/// be permute_axes(WatertightRay::make(...)) when KZ is gpu_runtime_axis, kz the ray's
/// dominant axis. nodes must not be empty.
template <typename Policy, bool Speculative, int KZ, typename Memory, typename Vote,
          typename Counters>
HITSCAN_INLINE void trace_gpu_bvh2(const Memory& mem, const BoxRay& br, const WatertightRay& wr,
                                   int kz, RayQuery& q, const Vote& vote, Counters& counters) {
  struct Entry {
    std::int32_t ref;
    float t_near;
  };
  Entry stack[gpu_bvh2_stack_size];
  int top = 0;
  // The next entry whose box the ray enters before the closest hit so far, or none.
  const auto pop = [&]() -> std::int32_t {
    while (top > 0) {
      const Entry e = stack[--top];
      if (e.t_near <= q.box_tmax()) return e.ref;
    }
    return gpu_no_node;
  };

  std::int32_t node = 0;            // the root is an inner node (see GpuBvh2::nodes)
  std::int32_t leaf = gpu_no_node;  // a leaf waiting for the leaf loop (any non-leaf: none)
  counters.node();
  while (node != gpu_no_node) {
    // Inner nodes, until this ray has a leaf (speculative: until every lane has one).
    while (gpu_is_inner(node)) {
      const GpuBvh2Node n = mem.node(node);
      float t0, t1;
      counters.box();
      counters.box();
      const bool hit0 = intersect_box(br, n.box[0], q.box_tmin(), q.box_tmax(), t0);
      const bool hit1 = intersect_box(br, n.box[1], q.box_tmin(), q.box_tmax(), t1);
      if (hit0 && hit1) {
        counters.node();
        counters.node();
        const bool first0 = t0 <= t1;
        stack[top++] = first0 ? Entry{n.child[1], t1} : Entry{n.child[0], t0};
        node = first0 ? n.child[0] : n.child[1];
      } else if (hit0 || hit1) {
        counters.node();
        node = hit0 ? n.child[0] : n.child[1];
      } else {
        node = pop();
      }
      if constexpr (Speculative) {
        if (gpu_is_leaf(node) && !gpu_is_leaf(leaf)) {
          leaf = node;
          node = pop();
        }
        if (!vote.any(!gpu_is_leaf(leaf))) break;
      }
    }
    if constexpr (!Speculative) {
      leaf = node;
      if (gpu_is_leaf(node)) node = pop();
    }
    // Leaves, as long as the next node is one.
    while (gpu_is_leaf(leaf)) {
      for (std::int32_t k = ~leaf;; ++k) {
        const GpuTriangle g = mem.triangle(k);
        if (test_gpu_triangle<Policy, KZ>(wr, kz, g, q, counters)) return;
        if (g.id & gpu_leaf_end) break;
      }
      leaf = node;
      if (gpu_is_leaf(node)) node = pop();
    }
  }
}

/// The host entry point of the tests: one ray, compile-time or run-time dominant axis.
template <typename Policy, bool Speculative, bool RuntimeAxis, typename Vote, typename Counters>
void trace_gpu_bvh2_host(const GpuBvh2& bvh, RayQuery& q, const Vote& vote, Counters& counters) {
  if (bvh.nodes.empty()) return;
  const GpuBvh2HostMemory mem{bvh.nodes.data(), bvh.tris.data()};
  const BoxRay br = BoxRay::make(q.org, q.dir);
  const WatertightRay wr = WatertightRay::make(q.org, q.dir);
  q.slack = box_slack(q.org, q.dir, bvh.bounds);
  if constexpr (RuntimeAxis) {
    trace_gpu_bvh2<Policy, Speculative, gpu_runtime_axis>(mem, br, permute_axes(wr), wr.kz, q,
                                                          vote, counters);
  } else {
    with_dominant_axis(wr, [&]<int KZ>() {
      trace_gpu_bvh2<Policy, Speculative, KZ>(mem, br, wr, wr.kz, q, vote, counters);
    });
  }
}

// ---- Ray sorting key ------------------------------------------------------------------------

/// Bits per dimension of the sort key (six dimensions: 60 bits).
inline constexpr int ray_key_bits = 10;

/// x in [lo, hi] to 0 .. 2^ray_key_bits - 1, clamped; NaN (lo == hi, or x NaN) gives 0.
HITSCAN_INLINE std::uint32_t quantise_key(float x, float lo, float hi) {
  constexpr float cells = float(1u << ray_key_bits);
  const float s = (x - lo) / (hi - lo) * cells;
  if (!(s > 0.0f)) return 0;
  if (s >= cells - 1.0f) return (1u << ray_key_bits) - 1;
  return static_cast<std::uint32_t>(s);
}

/// Spreads the low ray_key_bits bits of v to every sixth bit (bit b to bit 6 b).
HITSCAN_INLINE std::uint64_t spread_6(std::uint32_t v) {
  std::uint64_t out = 0;
  for (int b = 0; b < ray_key_bits; ++b) out |= std::uint64_t((v >> b) & 1u) << (6 * b);
  return out;
}

/// Morton code over (origin in the scene box, unit direction): rays close in both get close
/// keys. Bit 6 b + 5 - k holds bit b of dimension k (origin x, y, z, direction x, y, z), so the
/// highest bits split space and direction coarsest first. Origins outside the box are clamped.
HITSCAN_INLINE std::uint64_t ray_sort_key(Vec3f org, Vec3f dir, const Aabb& box) {
  const float len = std::sqrt(dot(dir, dir));
  const std::uint32_t q[6] = {quantise_key(org.x, box.lo.x, box.hi.x),
                              quantise_key(org.y, box.lo.y, box.hi.y),
                              quantise_key(org.z, box.lo.z, box.hi.z),
                              quantise_key(dir.x / len, -1.0f, 1.0f),
                              quantise_key(dir.y / len, -1.0f, 1.0f),
                              quantise_key(dir.z / len, -1.0f, 1.0f)};
  std::uint64_t key = 0;
  for (int k = 0; k < 6; ++k) key |= spread_6(q[k]) << (5 - k);
  return key;
}

}  // namespace hitscan
