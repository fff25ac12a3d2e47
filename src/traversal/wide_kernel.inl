// The wide-BVH single-ray kernel, written once over Vec<W> and compiled per instruction set:
// a kernel TU includes this inside its own namespace, after a vec_*.inl that defines
//   Vec<W>::load/set1/store, + - * /, min_of/max_of (NaN-ignoring, like minps/maxps) and
//   mask_le/lt/gt/eq (one bit per lane)
// for W = 4 (triangle blocks) and W = N (node boxes), within a "#pragma GCC target" region.
// Every operation is the one of the scalar tests (geometry/aabb.hpp, geometry/triangle.hpp)
// in the same order, so each kernel returns bitwise the hits of naive.

/// Per-ray constants of the box test, broadcast to N lanes.
template <int N>
struct WideBoxRay {
  Vec<N> org[3], inv[3], inv_far[3];  // inv_far: inv * robust_far_scale_folded
  std::uint32_t near_row[3], far_row[3];  // byte offsets of the near/far planes' rows in a node

  static HITSCAN_INLINE WideBoxRay make(const BoxRay& br) {
    WideBoxRay r;
    for (int a = 0; a < 3; ++a) {
      r.org[a] = Vec<N>::set1(br.org[a]);
      r.inv[a] = Vec<N>::set1(br.inv_dir[a]);
      r.inv_far[a] = Vec<N>::set1(br.inv_dir[a] * robust_far_scale_folded);
      const std::uint32_t lo = std::uint32_t(a * N * sizeof(float));
      const std::uint32_t hi = std::uint32_t((3 + a) * N * sizeof(float));
      r.near_row[a] = br.negative[a] ? hi : lo;
      r.far_row[a] = br.negative[a] ? lo : hi;
    }
    return r;
  }
};

/// The slab test of all N children at once; bit k set when the ray enters child k within
/// [tmin, tmax], with its entry distance in t_near[k].
template <int N>
HITSCAN_INLINE unsigned intersect_children(const WideNode<N>& node, const WideBoxRay<N>& r,
                                           float tmin, float tmax, Vec<N>& t_near) {
  const char* base = reinterpret_cast<const char*>(&node);
  Vec<N> t0 = Vec<N>::set1(tmin), t1 = Vec<N>::set1(tmax);
  for (int a = 0; a < 3; ++a) {
    const Vec<N> near_plane = Vec<N>::load(reinterpret_cast<const float*>(base + r.near_row[a]));
    const Vec<N> far_plane = Vec<N>::load(reinterpret_cast<const float*>(base + r.far_row[a]));
    t0 = max_of((near_plane - r.org[a]) * r.inv[a], t0);
    t1 = min_of((far_plane - r.org[a]) * r.inv_far[a], t1);
  }
  t_near = t0;
  return mask_le(t0, t1);
}

/// Per-ray constants of the watertight test, broadcast to 4 lanes.
struct WideTriangleRay {
  Vec<4> org[3], sx, sy, sz;
  static HITSCAN_INLINE WideTriangleRay make(const WatertightRay& wr) {
    return {{Vec<4>::set1(wr.org.x), Vec<4>::set1(wr.org.y), Vec<4>::set1(wr.org.z)},
            Vec<4>::set1(wr.sx), Vec<4>::set1(wr.sy), Vec<4>::set1(wr.sz)};
  }
};

HITSCAN_INLINE Triangle lane_triangle(const Tri4& b, int lane) {
  const auto vertex = [&](int v) { return Vec3f{b.p[v][0][lane], b.p[v][1][lane], b.p[v][2][lane]}; };
  return {vertex(0), vertex(1), vertex(2)};
}

/// Lanes whose three edge functions share one strict sign: the ray passes inside the
/// triangle, off its edges. This is exactly "no mixed signs and no zero" of the scalar test
/// (geometry/triangle.hpp) for finite values; NaN lanes (padding, some degenerate triangles)
/// compare false everywhere, so they are never inside, as the scalar test's NaN t never hits.
template <int W>
HITSCAN_INLINE unsigned strictly_inside(Vec<W> u, Vec<W> v, Vec<W> w, Vec<W> zero) {
  return (mask_gt(u, zero) & mask_gt(v, zero) & mask_gt(w, zero)) |
         (mask_lt(u, zero) & mask_lt(v, zero) & mask_lt(w, zero));
}

/// The watertight test of four triangles at once; records hits in q like test_triangle.
/// Returns true when the policy says stop.
template <typename Policy, int KZ, typename Counters>
HITSCAN_INLINE bool intersect_block(const Tri4& b, const WideTriangleRay& r,
                                    const WatertightRay& wr, RayQuery& q, Counters& counters) {
  constexpr int KX = (KZ + 1) % 3, KY = (KZ + 2) % 3;
  if constexpr (std::is_same_v<Counters, RayCounters>)
    for (int lane = 0; lane < 4; ++lane)
      if (b.id[lane] != wide_padding_id) counters.triangle();
  using V = Vec<4>;
  const V az = V::load(b.p[0][KZ]) - r.org[KZ], bz = V::load(b.p[1][KZ]) - r.org[KZ];
  const V cz = V::load(b.p[2][KZ]) - r.org[KZ];
  const V ax = (V::load(b.p[0][KX]) - r.org[KX]) - r.sx * az;
  const V ay = (V::load(b.p[0][KY]) - r.org[KY]) - r.sy * az;
  const V bx = (V::load(b.p[1][KX]) - r.org[KX]) - r.sx * bz;
  const V by = (V::load(b.p[1][KY]) - r.org[KY]) - r.sy * bz;
  const V cx = (V::load(b.p[2][KX]) - r.org[KX]) - r.sx * cz;
  const V cy = (V::load(b.p[2][KY]) - r.org[KY]) - r.sy * cz;
  const V u = cx * by - cy * bx, v = ax * cy - ay * cx, w = bx * ay - by * ax;
  const V zero = V::set1(0.0f);
  const unsigned on_edge = mask_eq(u, zero) | mask_eq(v, zero) | mask_eq(w, zero);
  const unsigned inside = strictly_inside(u, v, w, zero) & 0xfu;
  // Most blocks stop here, before the determinant's division and t.
  if (!inside && !on_edge) [[likely]] return false;
  const V det = u + v + w;
  const V inv_det = V::set1(1.0f) / det;
  const V t = (u * az + v * bz + w * cz) * r.sz * inv_det;
  unsigned hit = inside & ~mask_eq(det, zero) & mask_gt(t, V::set1(q.tmin)) &
                 mask_lt(t, V::set1(q.tmax));
  if (!hit && !on_edge) return false;

  alignas(16) float ts[4], us[4], vs[4];
  t.store(ts), (v * inv_det).store(us), (w * inv_det).store(vs);
  // Lanes exactly on an edge in float take the scalar test, which decides them in double.
  for (unsigned m = on_edge; m; m &= m - 1) {
    const int lane = __builtin_ctz(m);
    TriangleHit h;
    if (intersect_triangle<KZ>(wr, lane_triangle(b, lane), q.tmin, q.tmax, h)) {
      hit |= 1u << lane;
      ts[lane] = h.t, us[lane] = h.u, vs[lane] = h.v;
    }
  }
  // In lane order with tmax shrinking, as the scalar loop over the four triangles would.
  for (; hit; hit &= hit - 1) {
    const int lane = __builtin_ctz(hit);
    if (!(ts[lane] < q.tmax)) continue;
    if (record_hit<Policy>(q, {ts[lane], us[lane], vs[lane]}, b.id[lane])) return true;
  }
  return false;
}

/// A node or leaf still to visit, with the distance at which the ray enters its box.
struct WideEntry {
  std::uint32_t child;
  std::uint32_t blocks;  // 0: inner node (child is a node index); else a leaf's Tri4 blocks
  float t_near;
};

/// Front to back from `current`: all children's boxes are tested at once; the hit ones are
/// sorted by entry distance, the nearest visited next and the others pushed farthest first,
/// each with its entry distance so that it is skipped when popped behind the closest hit
/// found meanwhile. Occlusion queries (AnyHit) push the hit children unsorted.
template <typename Policy, int KZ, int N, typename Counters>
HITSCAN_INLINE void trace_wide_from(const BvhN<N>& bvh, const WatertightRay& wr,
                                    const WideBoxRay<N>& br, const WideTriangleRay& tr,
                                    RayQuery& q, Counters& counters, WideEntry current) {
  using Entry = WideEntry;
  Entry stack[wide_max_depth * (N - 1) + 1];
  std::size_t top = 0;
  for (;;) {
    counters.node();
    if (current.blocks == 0) {
      const WideNode<N>& node = bvh.nodes[current.child];
      // The node spans N / 2 cache lines; ask for all of them before the boxes are read.
      for (std::size_t line = 64; line < sizeof(WideNode<N>); line += 64)
        __builtin_prefetch(reinterpret_cast<const char*>(&node) + line);
      if constexpr (std::is_same_v<Counters, RayCounters>)
        for (int k = 0; k < N; ++k)
          if (node.used(k)) counters.box();
      Vec<N> t_near;
      unsigned hit = intersect_children(node, br, q.box_tmin(), q.box_tmax(), t_near);
      if (hit) {
        alignas(32) float ts[N];
        t_near.store(ts);
        int k = __builtin_ctz(hit);
        hit &= hit - 1;
        if (!hit) {  // one child: no sorting, no stack traffic
          current = {node.child[k], node.blocks[k], ts[k]};
          continue;
        }
        if constexpr (Policy::stop_at_first_hit) {
          // Any hit ends an occlusion query wherever it lies, so the order of the children
          // hardly matters: they are pushed as found, the sort (and its mispredicted
          // branches) costing more than the few extra nodes a nearest-first order saves.
          for (;;) {
            stack[top++] = Entry{node.child[k], node.blocks[k], ts[k]};
            if (!hit) break;
            k = __builtin_ctz(hit);
            hit &= hit - 1;
          }
          current = stack[--top];
          continue;
        }
        // Each hit child goes straight to its place in the order of decreasing distance, so
        // the nearest ends on top and is popped at once. Its place is the number of hit
        // children farther away (or as far, earlier in the node), counted with one compare
        // of all N entry distances: no branch on the distances, which an insertion sort
        // mispredicts at every step.
        hit |= 1u << k;
        const std::size_t base = top;
        for (unsigned m = hit; m; m &= m - 1) {
          const int c = __builtin_ctz(m);
          const Vec<N> tc = Vec<N>::set1(ts[c]);
          const unsigned farther = (mask_gt(t_near, tc) | (mask_eq(t_near, tc) & ((1u << c) - 1u))) & hit;
          stack[base + std::size_t(__builtin_popcount(farther))] = Entry{node.child[c], node.blocks[c], ts[c]};
        }
        top += std::size_t(__builtin_popcount(hit));
        current = stack[--top];
        continue;
      }
    } else {
      for (std::uint32_t b = current.child; b < current.child + current.blocks; ++b)
        if (intersect_block<Policy, KZ>(bvh.blocks[b], tr, wr, q, counters)) return;
    }
    for (;;) {
      if (top == 0) return;
      current = stack[--top];
      if (current.t_near <= q.box_tmax()) break;
    }
  }
}

/// One ray from the root: the root box first, in scalar, so that a ray that misses the scene
/// costs one box test (and none of the watertight set-up).
template <typename Policy, int N, typename Counters>
HITSCAN_INLINE void trace_wide(const BvhN<N>& bvh, RayQuery& q, Counters& counters) {
  float t_root;
  counters.box();
  const BoxRay br = BoxRay::make(q.org, q.dir);
  q.slack = box_slack(q.org, q.dir, bvh.root_box);
  if (!intersect_box(br, bvh.root_box, q.box_tmin(), q.box_tmax(), t_root)) return;
  const WatertightRay wr = WatertightRay::make(q.org, q.dir);
  with_dominant_axis(wr, [&]<int KZ>() {
    trace_wide_from<Policy, KZ>(bvh, wr, WideBoxRay<N>::make(br), WideTriangleRay::make(wr), q,
                                counters, WideEntry{0, 0, t_root});
  });
}

template <typename Policy, int N, typename Counters>
void trace_wide_batch(const BvhN<N>& bvh, const RayBatchView& rays, std::size_t begin,
                      std::size_t end, const HitBatchView& hits, std::uint8_t* out,
                      const CounterBatchView* counters) {
  if (bvh.nodes.empty()) {
    trace_batch<Policy, Counters>(rays, begin, end, hits, out, counters, [](RayQuery&, Counters&) {});
    return;
  }
  trace_batch<Policy, Counters>(rays, begin, end, hits, out, counters,
                                [&](RayQuery& q, Counters& c) { trace_wide<Policy>(bvh, q, c); });
}

template <int N>
void intersect_wide(const BvhN<N>& bvh, const RayBatchView& rays, std::size_t begin,
                    std::size_t end, const HitBatchView& hits, const CounterBatchView* counters) {
  if (counters) trace_wide_batch<ClosestHit, N, RayCounters>(bvh, rays, begin, end, hits, nullptr, counters);
  else trace_wide_batch<ClosestHit, N, NoCounters>(bvh, rays, begin, end, hits, nullptr, nullptr);
}

template <int N>
void occluded_wide(const BvhN<N>& bvh, const RayBatchView& rays, std::size_t begin,
                   std::size_t end, std::uint8_t* out, const CounterBatchView* counters) {
  if (counters) trace_wide_batch<AnyHit, N, RayCounters>(bvh, rays, begin, end, {}, out, counters);
  else trace_wide_batch<AnyHit, N, NoCounters>(bvh, rays, begin, end, {}, out, nullptr);
}

