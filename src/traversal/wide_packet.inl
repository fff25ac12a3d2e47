// Packets of 16 coherent rays through a wide BVH (after Wald, Boulos and Shirley 2007, with
// the single-ray fallback of Benthin et al. 2012), written over Vec<16> and compiled per
// instruction set like wide_kernel.inl, which must be included first.
//
// A coherent packet's rays share their direction signs and dominant axis, so they share the
// near and far planes of every box and the permutation of the watertight test; a mixed packet
// (rays of any directions from close origins) picks the planes per lane and tests its leaves
// ray by ray (trace_packet's Mixed). Each node is fetched
// once for the whole packet; each child box is tested against all 16 rays at once, and
// visited with the mask of the rays that enter it (rays whose closest hit lies before a
// child's entry are dropped when it is popped). When fewer than packet_min_active rays of
// a packet (packet_min_active_narrow for nearly parallel ones) remain in a subtree, they
// finish it one at a time with the single-ray kernel.
// Every per-ray operation is that of the scalar tests, so the hits are bitwise those of
// naive (and of the single-ray kernel).

inline constexpr int packet_size = 16;
inline constexpr int packet_min_active = 4;
// Nearly parallel rays (camera rays, shadow rays to one light: direction slopes within
// packet_narrow_slope of each other) keep visiting the same nodes, so they stay a packet to
// the last ray (cheaper than setting up the last one alone); wider ones (diffuse bounces
// sorted into one octant) split up sooner and go on alone below packet_min_active
// (docs/results/kernel_steps.txt, steps 6 and 10).
inline constexpr int packet_min_active_narrow = 1;
inline constexpr float packet_narrow_slope = 0.1f;
inline constexpr int packet_min_mixed = 8;  // rays entering the root for a mixed packet
inline constexpr float packet_mixed_spread = 0.25f;  // origins within this share of the root box

template <typename Counters>
HITSCAN_INLINE void count_lanes(Counters* counters, unsigned mask, void (Counters::*what)()) {
  if constexpr (std::is_same_v<Counters, RayCounters>)
    for (; mask; mask &= mask - 1) (counters[__builtin_ctz(mask)].*what)();
}

/// 16 consecutive rays of a batch in SoA form with the per-ray constants of the box and
/// watertight tests and the root box test, all computed lane by lane in straight-line loops
/// that the compiler vectorizes (16 divisions in one instruction instead of 16 scalar ones,
/// no branch on the dominant axis). Rays that miss the root box then cost almost nothing.
struct alignas(64) PacketRays {
  float org[3][packet_size], dir[3][packet_size], inv[3][packet_size];
  float inv_far[3][packet_size];  // inv * robust_far_scale_folded, for lanes traced alone
  float tmin[packet_size], tmax[packet_size], slack[packet_size], t_root[packet_size];
  float sx[packet_size], sy[packet_size], sz[packet_size];
  std::uint32_t exclude[packet_size];  // RayBatchView::excluded
  bool excluding;                      // any ray of the batch excludes a triangle
  std::int32_t kz[packet_size];
  std::uint32_t sign[packet_size];  // direction sign bits (x: 1, y: 2, z: 4) | kz << 3
  unsigned enters;                  // rays that enter the root box within [tmin, tmax]

  HITSCAN_INLINE void load(const RayBatchView& rays, std::size_t first, const Aabb& root) {
    for (int l = 0; l < packet_size; ++l) {
      const std::size_t i = first + std::size_t(l);
      for (int a = 0; a < 3; ++a) {
        org[a][l] = rays.origins[3 * i + std::size_t(a)];
        dir[a][l] = rays.directions[3 * i + std::size_t(a)];
      }
      // The raw bounds: RayBatchView::t_min's branch would keep this loop scalar.
      tmin[l] = rays.tmin[i * rays.tmin_stride], tmax[l] = rays.t_max(i);
    }
    if (rays.include_tmin) [[unlikely]]
      for (int l = 0; l < packet_size; ++l) tmin[l] = rays.t_min(first + std::size_t(l));
    excluding = rays.exclude_prim != nullptr;
    for (int l = 0; l < packet_size; ++l)
      exclude[l] = excluding ? rays.excluded(first + std::size_t(l)) : 0xffffffffu;
    // The operations of BoxRay::make, WatertightRay::make, box_slack and intersect_box, per
    // lane.
    std::uint32_t entered[packet_size];
    for (int l = 0; l < packet_size; ++l) {
      const float dx = dir[0][l], dy = dir[1][l], dz = dir[2][l];
      const float ax = std::abs(dx), ay = std::abs(dy), az = std::abs(dz);
      const int k = (ax >= ay && ax >= az) ? 0 : (ay >= az ? 1 : 2);  // largest_axis
      const float dk = k == 0 ? dx : k == 1 ? dy : dz;
      const float dkx = k == 0 ? dy : k == 1 ? dz : dx, dky = k == 0 ? dz : k == 1 ? dx : dy;
      kz[l] = k;
      sx[l] = dkx / dk, sy[l] = dky / dk, sz[l] = 1.0f / dk;
      const bool nx = std::signbit(dx), ny = std::signbit(dy), nz = std::signbit(dz);
      sign[l] = std::uint32_t(nx) | std::uint32_t(ny) << 1 | std::uint32_t(nz) << 2 |
                std::uint32_t(k) << 3;
      const float lo[3] = {root.lo.x, root.lo.y, root.lo.z}, hi[3] = {root.hi.x, root.hi.y, root.hi.z};
      slack[l] = box_slack({org[0][l], org[1][l], org[2][l]}, {dx, dy, dz}, root);
      float t0 = tmin[l] - slack[l], t1 = tmax[l] + slack[l];
      const bool neg[3] = {nx, ny, nz};
      const float d[3] = {dx, dy, dz};
      for (int a = 0; a < 3; ++a) {
        const float inv_a = 1.0f / d[a];
        inv[a][l] = inv_a;
        inv_far[a][l] = inv_a * robust_far_scale_folded;
        const float near = ((neg[a] ? hi[a] : lo[a]) - org[a][l]) * inv_a;
        const float far = ((neg[a] ? lo[a] : hi[a]) - org[a][l]) * inv_a * robust_far_scale;
        t0 = near > t0 ? near : t0;
        t1 = far < t1 ? far : t1;
      }
      t_root[l] = t0;
      entered[l] = t0 <= t1 ? 1u : 0u;
    }
    enters = 0;
    for (int l = 0; l < packet_size; ++l) enters |= entered[l] << l;
  }

  /// True when the origins of `lanes` lie within a box of side `fraction` of the root box's
  /// largest side: rays starting close together share their upper nodes whatever their
  /// directions (diffuse bounces from neighbouring pixels), rays from all over the scene
  /// share only the root.
  HITSCAN_INLINE bool close_origins(unsigned lanes, const Aabb& root, float fraction) const {
    const Vec3f e = root.extent();
    const float side = std::max(e.x, std::max(e.y, e.z)) * fraction;
    for (int a = 0; a < 3; ++a) {
      float lo = std::numeric_limits<float>::infinity(), hi = -lo;
      for (unsigned m = lanes; m; m &= m - 1)
        lo = std::min(lo, org[a][__builtin_ctz(m)]), hi = std::max(hi, org[a][__builtin_ctz(m)]);
      if (!(hi - lo <= side)) return false;
    }
    return true;
  }

  /// True when the directions of `lanes` (coherent ones: one dominant axis) differ in slope
  /// against that axis by at most `slope` on both other axes.
  HITSCAN_INLINE bool narrow(unsigned lanes, float slope) const {
    for (const float* s : {sx, sy}) {
      float lo = std::numeric_limits<float>::infinity(), hi = -lo;
      for (unsigned m = lanes; m; m &= m - 1)
        lo = std::min(lo, s[__builtin_ctz(m)]), hi = std::max(hi, s[__builtin_ctz(m)]);
      if (!(hi - lo <= slope)) return false;
    }
    return true;
  }

  /// True when the rays of `lanes` share their direction signs and dominant axis.
  HITSCAN_INLINE bool coherent(unsigned lanes) const {
    const std::uint32_t first = sign[__builtin_ctz(lanes)];
    unsigned same = 0;
    for (int l = 0; l < packet_size; ++l) same |= std::uint32_t(sign[l] == first) << l;
    return (same & lanes) == lanes;
  }

  HITSCAN_INLINE RayQuery query(int l) const {
    RayQuery q;
    q.org = {org[0][l], org[1][l], org[2][l]};
    q.dir = {dir[0][l], dir[1][l], dir[2][l]};
    q.tmin = tmin[l], q.tmax = tmax[l], q.slack = slack[l];
    q.exclude = exclude[l];
    return q;
  }
  HITSCAN_INLINE WatertightRay watertight(int l) const {
    WatertightRay r;
    r.org = {org[0][l], org[1][l], org[2][l]};
    r.kz = kz[l], r.sx = sx[l], r.sy = sy[l], r.sz = sz[l];
    return r;
  }
  HITSCAN_INLINE BoxRay box_ray(int l) const {
    return {{org[0][l], org[1][l], org[2][l]},
            {inv[0][l], inv[1][l], inv[2][l]},
            {bool(sign[l] & 1u), bool(sign[l] & 2u), bool(sign[l] & 4u)}};
  }
};

/// The answers of a packet's rays, lane by lane; a ray's t is its PacketRays::tmax once
/// prim is set.
struct alignas(64) PacketHits {
  float u[packet_size], v[packet_size];
  std::uint32_t prim[packet_size];

  HITSCAN_INLINE void clear() {
    for (int l = 0; l < packet_size; ++l) prim[l] = RayQuery{}.prim;
  }
  HITSCAN_INLINE bool found(int l) const { return prim[l] != RayQuery{}.prim; }
  /// Takes lane l's answer from a query traced alone, if it found one.
  HITSCAN_INLINE void take(int l, const RayQuery& q, float* tmax) {
    if (!q.found()) return;
    prim[l] = q.prim, u[l] = q.hit.u, v[l] = q.hit.v;
    tmax[l] = q.tmax;
  }
};

/// One lane of p alone, from `from` (the root, whose test p has done, or a packet's subtree),
/// in the kernel of its dominant axis KZ; its answer is written back to h and p.tmax.
/// The kernel's per-ray constants are broadcast straight from p's rows, with no ray structs
/// in between (packets whose rays stay together never build them). Out of line, so that the
/// packet loops stay small.
template <typename Policy, int KZ, int N, typename Counters>
[[gnu::noinline]] void trace_lane_axis(const BvhN<N>& bvh, PacketRays& p, int l, PacketHits& h,
                                       Counters& c, WideEntry from) {
  RayQuery q = p.query(l);
  const WatertightRay wr = p.watertight(l);
  WideBoxRay<N> br;
  const std::uint32_t sign = p.sign[l];
  for (int a = 0; a < 3; ++a) {
    br.org[a] = Vec<N>::set1(p.org[a][l]);
    br.inv[a] = Vec<N>::set1(p.inv[a][l]);
    br.inv_far[a] = Vec<N>::set1(p.inv_far[a][l]);
    const std::uint32_t lo = std::uint32_t(a * N * sizeof(float)), hi = lo + std::uint32_t(3 * N * sizeof(float));
    const bool negative = (sign >> a) & 1u;
    br.near_row[a] = negative ? hi : lo;
    br.far_row[a] = negative ? lo : hi;
  }
  const WideTriangleRay tr{{Vec<4>::set1(p.org[0][l]), Vec<4>::set1(p.org[1][l]), Vec<4>::set1(p.org[2][l])},
                           Vec<4>::set1(p.sx[l]), Vec<4>::set1(p.sy[l]), Vec<4>::set1(p.sz[l])};
  trace_wide_from<Policy, KZ>(bvh, wr, br, tr, q, c, from);
  h.take(l, q, p.tmax);
}

// The dispatch stays out of line too: inlined, its three calls made the packet loops slower
// (AVX-512 shadow packets on the bunny lost 6%).
template <typename Policy, int N, typename Counters>
[[gnu::noinline]] void trace_lane(const BvhN<N>& bvh, PacketRays& p, int l, PacketHits& h,
                                  Counters& c, WideEntry from) {
  switch (p.kz[l]) {
    case 0: return trace_lane_axis<Policy, 0>(bvh, p, l, h, c, from);
    case 1: return trace_lane_axis<Policy, 1>(bvh, p, l, h, c, from);
    default: return trace_lane_axis<Policy, 2>(bvh, p, l, h, c, from);
  }
}

struct alignas(64) PacketEntry {
  float t_near[packet_size];  // per ray: entry distance into the box
  std::uint32_t child, blocks, mask;
};

/// The rays `lanes` of p (all entering the root box) as one packet; counters are per
/// lane, h and p.tmax hold each ray's answer on return. Coherent packets (Mixed = false: one octant,
/// one dominant axis KZ) share the near and far planes of every box and test each triangle
/// against all rays at once. Mixed packets (any octants and axes, KZ unused) choose the planes
/// per lane with a blend and test leaves ray by ray with the single-ray block test: they still
/// share the fetch and the test of every node among rays that start close together, as
/// diffuse bounces from neighbouring pixels do. Spread: the directions are not within
/// packet_narrow_slope (always so for mixed packets), which changes how children are pushed.
/// Below min_active active rays, the rest of a subtree is traced lane by lane.
template <typename Policy, bool Mixed, int KZ, bool Spread, int N, typename Counters>
HITSCAN_INLINE void trace_packet(const BvhN<N>& bvh, PacketRays& p, unsigned lanes, PacketHits& h,
                                 Counters* counters, int min_active) {
  using V = Vec<packet_size>;
  constexpr int KX = (KZ + 1) % 3, KY = (KZ + 2) % 3;
  float* const tmax = p.tmax;
  const float* const tmin = p.tmin;
  const V o[3] = {V::load(p.org[0]), V::load(p.org[1]), V::load(p.org[2])};
  const V id[3] = {V::load(p.inv[0]), V::load(p.inv[1]), V::load(p.inv[2])};
  const V scale = V::set1(robust_far_scale_folded);
  const V id_far[3] = {id[0] * scale, id[1] * scale, id[2] * scale};
  const V vtmin = V::load(p.tmin), vslack = V::load(p.slack), vbox_tmin = vtmin - vslack;
  const V vsx = V::load(p.sx), vsy = V::load(p.sy), vsz = V::load(p.sz);
  const V zero = V::set1(0.0f);
  const std::uint32_t signs = p.sign[__builtin_ctz(lanes)];
  const bool negative[3] = {bool(signs & 1u), bool(signs & 2u), bool(signs & 4u)};
  const V dir[3] = {V::load(p.dir[0]), V::load(p.dir[1]), V::load(p.dir[2])};  // Mixed: signs

  // Slab test of one box (given by its planes) against the rays of mask.
  const auto intersect_planes = [&](const float* lo, const float* hi, unsigned mask, V& t_near) {
    V t0 = vbox_tmin, t1 = V::load(tmax) + vslack;
    for (int a = 0; a < 3; ++a) {
      if constexpr (Mixed) {
        const V lo_plane = V::set1(lo[a]), hi_plane = V::set1(hi[a]);
        t0 = max_of((select_negative(dir[a], hi_plane, lo_plane) - o[a]) * id[a], t0);
        t1 = min_of((select_negative(dir[a], lo_plane, hi_plane) - o[a]) * id_far[a], t1);
      } else {
        const float near_plane = negative[a] ? hi[a] : lo[a], far_plane = negative[a] ? lo[a] : hi[a];
        t0 = max_of((V::set1(near_plane) - o[a]) * id[a], t0);
        t1 = min_of((V::set1(far_plane) - o[a]) * id_far[a], t1);
      }
    }
    t_near = t0;
    return mask_le(t0, t1) & mask;
  };

  PacketEntry stack[wide_max_depth * (N - 1) + 1 + N];  // + N: a Spread node writes all N
  std::memcpy(stack[0].t_near, p.t_root, sizeof(p.t_root));  // the root test was done by load()
  stack[0].child = 0, stack[0].blocks = 0, stack[0].mask = lanes;
  std::size_t top = 1;
  unsigned alive = 0xffffu;  // AnyHit: rays not yet blocked
  while (top > 0) {
    --top;
    // Copied: pushing the children reuses this slot.
    const std::uint32_t child = stack[top].child, blocks = stack[top].blocks;
    unsigned active =
        stack[top].mask & alive & mask_le(V::load(stack[top].t_near), V::load(tmax) + vslack);
    if (!active) continue;
    if (__builtin_popcount(active) < min_active) {
      for (unsigned m = active; m; m &= m - 1) {
        const int l = __builtin_ctz(m);
        trace_lane<Policy>(bvh, p, l, h, counters[l], WideEntry{child, blocks, stack[top].t_near[l]});
        if (Policy::stop_at_first_hit && h.found(l)) alive &= ~(1u << l);
      }
      continue;
    }
    count_lanes(counters, active, &Counters::node);
    if (blocks == 0) {
      const WideNode<N>& node = bvh.nodes[child];
      for (std::size_t line = 64; line < sizeof(WideNode<N>); line += 64)
        __builtin_prefetch(reinterpret_cast<const char*>(&node) + line);
      const std::size_t base = top;
      const int first = __builtin_ctz(active);  // children are ordered by its entry distance
      float key[N];
      if constexpr (Spread) {
        // Packets of spread directions write every child's entry at the top of the stack and
        // keep it when some ray enters it: no branch per child on its mask, which the
        // predictor cannot learn for them (unused slots have empty boxes, which no ray
        // enters). Narrow packets keep the branches, which they predict well, and skip the
        // stores (this form cost them 6-15%: docs/results/kernel_steps.txt, step 8).
        for (int k = 0; k < N; ++k) {
          if constexpr (std::is_same_v<Counters, RayCounters>)
            if (node.used(k)) count_lanes(counters, active, &Counters::box);
          const float lo[3] = {node.lo[0][k], node.lo[1][k], node.lo[2][k]};
          const float hi[3] = {node.hi[0][k], node.hi[1][k], node.hi[2][k]};
          V t_near;
          const unsigned mask = intersect_planes(lo, hi, active, t_near);
          PacketEntry& slot = stack[top];
          t_near.store(slot.t_near);
          slot.child = node.child[k], slot.blocks = node.blocks[k], slot.mask = mask;
          if constexpr (!Policy::stop_at_first_hit) {
            // The sort key, as below; lane 15 for a child no ray enters (dropped).
            const int lane = (mask >> first) & 1u ? first : __builtin_ctz(mask | 0x8000u);
            key[top - base] = slot.t_near[lane];
          }
          top += mask != 0;
        }
        if constexpr (!Policy::stop_at_first_hit)  // insertion by decreasing key, as below
          for (std::size_t i = base + 1; i < top; ++i)
            for (std::size_t j = i; j > base && key[j - 1 - base] < key[j - base]; --j) {
              std::swap(stack[j], stack[j - 1]);
              std::swap(key[j - base], key[j - 1 - base]);
            }
        continue;
      }
      for (int k = 0; k < N; ++k) {
        if (!node.used(k)) continue;
        count_lanes(counters, active, &Counters::box);
        const float lo[3] = {node.lo[0][k], node.lo[1][k], node.lo[2][k]};
        const float hi[3] = {node.hi[0][k], node.hi[1][k], node.hi[2][k]};
        V t_near;
        const unsigned mask = intersect_planes(lo, hi, active, t_near);
        if (!mask) continue;
        // Insert by decreasing key so that the nearest child is popped first.
        PacketEntry& slot = stack[top];
        t_near.store(slot.t_near);
        const float k_near = (mask >> first) & 1u ? slot.t_near[first] : slot.t_near[__builtin_ctz(mask)];
        slot.child = node.child[k], slot.blocks = node.blocks[k], slot.mask = mask;
        std::size_t j = top++;
        key[j - base] = k_near;
        if constexpr (Policy::stop_at_first_hit) continue;  // any order ends an occlusion query
        for (; j > base && key[j - 1 - base] < k_near; --j) {
          std::swap(stack[j], stack[j - 1]);
          std::swap(key[j - base], key[j - 1 - base]);
        }
      }
      continue;
    }
    if constexpr (Mixed) {  // the leaf ray by ray, each in its own axis permutation
      for (unsigned m = active; m; m &= m - 1) {
        const int l = __builtin_ctz(m);
        RayQuery q = p.query(l);
        const WatertightRay wr = p.watertight(l);
        const WideTriangleRay tr = WideTriangleRay::make(wr);
        with_dominant_axis(wr, [&]<int K>() {
          for (std::uint32_t b = child; b < child + blocks; ++b)
            if (intersect_block<Policy, K>(bvh.blocks[b], tr, wr, q, counters[l])) break;
        });
        h.take(l, q, tmax);
        if (Policy::stop_at_first_hit && h.found(l)) alive &= ~(1u << l);
      }
      if (Policy::stop_at_first_hit && !alive) break;
      continue;
    }
    for (std::uint32_t b = child; b < child + blocks; ++b) {
      const Tri4& blk = bvh.blocks[b];
      for (int lane = 0; lane < 4 && active; ++lane) {
        if (blk.id[lane] == wide_padding_id) continue;
        count_lanes(counters, active, &Counters::triangle);
        const V az = V::set1(blk.p[0][KZ][lane]) - o[KZ], bz = V::set1(blk.p[1][KZ][lane]) - o[KZ];
        const V cz = V::set1(blk.p[2][KZ][lane]) - o[KZ];
        const V ax = (V::set1(blk.p[0][KX][lane]) - o[KX]) - vsx * az;
        const V ay = (V::set1(blk.p[0][KY][lane]) - o[KY]) - vsy * az;
        const V bx = (V::set1(blk.p[1][KX][lane]) - o[KX]) - vsx * bz;
        const V by = (V::set1(blk.p[1][KY][lane]) - o[KY]) - vsy * bz;
        const V cx = (V::set1(blk.p[2][KX][lane]) - o[KX]) - vsx * cz;
        const V cy = (V::set1(blk.p[2][KY][lane]) - o[KY]) - vsy * cz;
        const V u = cx * by - cy * bx, v = ax * cy - ay * cx, w = bx * ay - by * ax;
        const unsigned on_edge =
            (mask_eq(u, zero) | mask_eq(v, zero) | mask_eq(w, zero)) & active;
        const unsigned inside = strictly_inside(u, v, w, zero) & active;
        if (!inside && !on_edge) continue;  // no division when no ray passes inside
        const V det = u + v + w;
        const V inv_det = V::set1(1.0f) / det;
        const V t = (u * az + v * bz + w * cz) * vsz * inv_det;
        unsigned hit = inside & ~mask_eq(det, zero) & mask_gt(t, vtmin) & mask_lt(t, V::load(tmax));
        if (!hit && !on_edge) continue;
        alignas(64) float ts[packet_size], us[packet_size], vs[packet_size];
        t.store(ts), (v * inv_det).store(us), (w * inv_det).store(vs);
        for (unsigned m = on_edge; m; m &= m - 1) {  // decided in double by the scalar test
          const int l = __builtin_ctz(m);
          TriangleHit th;
          if (intersect_triangle<KZ>(p.watertight(l), lane_triangle(blk, lane), tmin[l], tmax[l], th)) {
            hit |= 1u << l;
            ts[l] = th.t, us[l] = th.u, vs[l] = th.v;
          }
        }
        if (p.excluding) [[unlikely]]  // the triangle a lane leaves is no hit for it
          for (unsigned m = hit; m; m &= m - 1)
            if (blk.id[lane] == p.exclude[__builtin_ctz(m)]) hit &= ~(m & -m);
        for (unsigned m = hit; m; m &= m - 1) {
          const int l = __builtin_ctz(m);
          h.u[l] = us[l], h.v[l] = vs[l];
          h.prim[l] = blk.id[lane];
          tmax[l] = ts[l];
        }
        if constexpr (Policy::stop_at_first_hit) {
          alive &= ~hit;
          active &= ~hit;
        }
      }
    }
    if (Policy::stop_at_first_hit && !alive) break;
  }
}

/// Rays [begin, end) in groups of 16 consecutive rays: set up and tested against the root box
/// together; those that enter it travel as a packet when they are coherent, else alone.
/// Counted runs take the same paths.
template <typename Policy, int N, typename Counters>
void trace_packets(const BvhN<N>& bvh, const RayBatchView& rays, std::size_t begin,
                   std::size_t end, const HitBatchView& hits, std::uint8_t* out,
                   const CounterBatchView* counters) {
  std::size_t i = begin;
  PacketRays p;
  for (; i + packet_size <= end; i += packet_size) {
    p.load(rays, i, bvh.root_box);
    PacketHits h;
    h.clear();
    Counters c[packet_size];
    count_lanes(c, 0xffffu, &Counters::box);  // the root box
    const unsigned enters = p.enters;
    if (enters) {
      if (__builtin_popcount(enters) >= packet_min_active && p.coherent(enters)) {
        const auto coherent = [&]<bool Spread>() {
          constexpr int min_active = Spread ? packet_min_active : packet_min_active_narrow;
          switch (p.kz[__builtin_ctz(enters)]) {
            case 0: return trace_packet<Policy, false, 0, Spread>(bvh, p, enters, h, c, min_active);
            case 1: return trace_packet<Policy, false, 1, Spread>(bvh, p, enters, h, c, min_active);
            default: return trace_packet<Policy, false, 2, Spread>(bvh, p, enters, h, c, min_active);
          }
        };
        if (p.narrow(enters, packet_narrow_slope)) coherent.template operator()<false>();
        else coherent.template operator()<true>();
      } else if (__builtin_popcount(enters) >= packet_min_mixed &&
                 p.close_origins(enters, bvh.root_box, packet_mixed_spread)) {
        trace_packet<Policy, true, 0, true>(bvh, p, enters, h, c, packet_min_active);
      } else {
        for (unsigned m = enters; m; m &= m - 1) {
          const int l = __builtin_ctz(m);
          trace_lane<Policy>(bvh, p, l, h, c[l], WideEntry{0, 0, p.t_root[l]});
        }
      }
    }
    for (int l = 0; l < packet_size; ++l)
      store_answer<Policy>(i + std::size_t(l), h.found(l), p.tmax[l], h.u[l], h.v[l], h.prim[l],
                           c[l], hits, out, counters);
  }
  trace_wide_batch<Policy, N, Counters>(bvh, rays, i, end, hits, out, counters);
}

/// Rays [begin, end) in windows of at most ray_order_max_rays: each in its given order, or,
/// when its rays look like diffuse bounces (worth_reordering), as a copy in the order
/// reorder_rays gives, whose answers are then written back to the caller's order.
template <typename Policy, int N, typename Counters>
void trace_wide_batch_packets(const BvhN<N>& bvh, const RayBatchView& rays, std::size_t begin,
                              std::size_t end, const HitBatchView& hits, std::uint8_t* out,
                              const CounterBatchView* counters) {
  for (std::size_t first = begin; first < end; first += ray_order_max_rays) {
    const std::size_t last = std::min(end, first + ray_order_max_rays);
    if (!worth_reordering(rays, first, last, bvh.root_box)) {
      trace_packets<Policy, N, Counters>(bvh, rays, first, last, hits, out, counters);
      continue;
    }
    thread_local ReorderedWindow window;
    window.gather(rays, first, last, bvh.root_box);
    trace_packets<Policy, N, Counters>(bvh, window.rays(), 0, last - first, window.hits(hits),
                                       window.occluded(out), window.counters(counters));
    window.scatter(hits, out, counters);
  }
}

template <int N>
void intersect_wide_packets(const BvhN<N>& bvh, const RayBatchView& rays, std::size_t begin,
                            std::size_t end, const HitBatchView& hits,
                            const CounterBatchView* counters) {
  if (bvh.nodes.empty()) return intersect_wide<N>(bvh, rays, begin, end, hits, counters);
  if (counters)
    trace_wide_batch_packets<ClosestHit, N, RayCounters>(bvh, rays, begin, end, hits, nullptr, counters);
  else
    trace_wide_batch_packets<ClosestHit, N, NoCounters>(bvh, rays, begin, end, hits, nullptr, nullptr);
}

template <int N>
void occluded_wide_packets(const BvhN<N>& bvh, const RayBatchView& rays, std::size_t begin,
                           std::size_t end, std::uint8_t* out, const CounterBatchView* counters) {
  if (bvh.nodes.empty()) return occluded_wide<N>(bvh, rays, begin, end, out, counters);
  if (counters)
    trace_wide_batch_packets<AnyHit, N, RayCounters>(bvh, rays, begin, end, {}, out, counters);
  else
    trace_wide_batch_packets<AnyHit, N, NoCounters>(bvh, rays, begin, end, {}, out, nullptr);
}

template <int N>
void intersect_all_wide(const BvhN<N>& bvh, const RayBatchView& rays, std::size_t begin,
                        std::size_t end, HitSink& sink) {
  trace_all_batch(rays, begin, end, sink, [&](RayQuery& q, NoCounters& c) {
    if (!bvh.nodes.empty()) trace_wide<AllHits>(bvh, q, c);
  });
}

template <int N>
inline constexpr WideKernels<N> kernels{&intersect_wide<N>, &occluded_wide<N>,
                                        &intersect_wide_packets<N>, &occluded_wide_packets<N>,
                                        &intersect_all_wide<N>};
