// cuda.bvh2 on the host: the flattening (every node's child boxes are the bvh2's), the shared
// traversal of traversal/gpu_bvh2.hpp (the code the CUDA kernels run: while-while, speculative
// with a lone lane or a warp whose other lanes are never ready, compile-time and run-time
// dominant axis) against naive on every generator scene and the shared scenes, the ray-sort
// key against a plain bit-by-bit Morton code, and the honest absence: without CUDA or a
// device, cuda.bvh2 is left out of structures() and building it names what is missing.
#include <gtest/gtest.h>

#include <algorithm>
#include <string>
#include <vector>

#include "builders/binned_sah.hpp"
#include "builders/median.hpp"
#include "builders/prim_ref.hpp"
#include "builders/spatial_split.hpp"
#include "expect_hits.hpp"
#include "hitscan/error.hpp"
#include "layouts/gpu_bvh2.hpp"
#include "scenes.hpp"
#include "traversal/batch.hpp"
#include "traversal/gpu_bvh2.hpp"

namespace hitscan::test {
namespace {

const std::vector<Case>& cases() {
  static const std::vector<Case> c = generator_cases();
  return c;
}

ThreadPool& pool() { return ThreadPool::global(); }

Bvh2 binned(const Mesh& mesh, std::uint32_t leaf) {
  std::vector<PrimRef> refs = make_prim_refs(triangle_boxes(mesh));
  return build_binned_sah(refs, {16, 1, leaf, {}, 0}, pool());
}

bool same_box(const Aabb& a, const Aabb& b) {
  return same_bits(a.lo.x, b.lo.x) && same_bits(a.lo.y, b.lo.y) && same_bits(a.lo.z, b.lo.z) &&
         same_bits(a.hi.x, b.hi.x) && same_bits(a.hi.y, b.hi.y) && same_bits(a.hi.z, b.hi.z);
}

/// Every inner node of bvh, in order, against the flattened node of the same rank.
::testing::AssertionResult flattening_matches(const Bvh2& bvh, const GpuBvh2& g,
                                              std::span<const Triangle> tris) {
  std::size_t rank = 0;
  std::vector<std::int32_t> inner_index(bvh.nodes.size(), -1);
  for (std::size_t i = 0; i < bvh.nodes.size(); ++i)
    if (!bvh.nodes[i].is_leaf()) inner_index[i] = static_cast<std::int32_t>(rank++);
  if (bvh.nodes.size() == 1) rank = 1;  // a leaf root gets one node
  if (g.nodes.size() != rank)
    return ::testing::AssertionFailure() << g.nodes.size() << " nodes for " << rank << " inner";
  for (std::size_t k = 0; k < g.tris.size(); ++k) {
    const std::uint32_t id = bvh.prim_ids[k];
    if ((g.tris[k].id & ~gpu_leaf_end) != id)
      return ::testing::AssertionFailure() << "triangle slot " << k << " has the wrong id";
    const Triangle& t = tris[id];
    const Aabb a{t.p0, t.p1}, b{g.tris[k].p0, g.tris[k].p1};
    if (!same_box(a, b) || !same_bits(t.p2.x, g.tris[k].p2.x) ||
        !same_bits(t.p2.y, g.tris[k].p2.y) || !same_bits(t.p2.z, g.tris[k].p2.z))
      return ::testing::AssertionFailure() << "triangle slot " << k << " has other vertices";
  }
  if (bvh.nodes.size() == 1) {
    if (!same_box(g.nodes[0].box[0], bvh.nodes[0].box) || !g.nodes[0].box[1].empty())
      return ::testing::AssertionFailure() << "leaf root: wrong boxes";
    return ::testing::AssertionSuccess();
  }
  for (std::size_t i = 0; i < bvh.nodes.size(); ++i) {
    const Bvh2Node& n = bvh.nodes[i];
    if (n.is_leaf()) continue;
    const GpuBvh2Node& gn = g.nodes[static_cast<std::size_t>(inner_index[i])];
    const std::size_t children[2] = {i + 1, n.index};
    for (int c = 0; c < 2; ++c) {
      const Bvh2Node& child = bvh.nodes[children[c]];
      if (!same_box(gn.box[c], child.box))
        return ::testing::AssertionFailure() << "node " << i << " child " << c << ": other box";
      const std::int32_t expected =
          child.is_leaf() ? ~static_cast<std::int32_t>(child.index) : inner_index[children[c]];
      if (gn.child[c] != expected || gn.leaf_size[c] != (child.is_leaf() ? child.count : 0u))
        return ::testing::AssertionFailure() << "node " << i << " child " << c << ": other child";
    }
  }
  return ::testing::AssertionSuccess();
}

TEST(CudaHostFlatten, ChildBoxesAreTheBvh2s) {
  for (const Case& c : cases()) {
    SCOPED_TRACE(c.scene.name);
    const Mesh mesh = c.scene.mesh();
    const std::vector<Triangle> tris = make_triangles(mesh);
    std::vector<PrimRef> refs = make_prim_refs(triangle_boxes(mesh));
    const Bvh2 trees[] = {binned(mesh, 4), binned(mesh, 1), build_median(refs, {2, 0}, pool())};
    for (const Bvh2& bvh : trees) {
      const GpuBvh2 g = flatten_gpu_bvh2(bvh, tris);
      EXPECT_EQ(g.validate(mesh.triangle_count()), "");
      EXPECT_TRUE(flattening_matches(bvh, g, tris));
    }
  }
}

TEST(CudaHostFlatten, LeafRootAndEmptyTree) {
  const float v[] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  const std::int32_t f[] = {0, 1, 2, 0, 2, 1};
  const Mesh mesh = Mesh::from_arrays(v, 3, f, 2);
  const std::vector<Triangle> tris = make_triangles(mesh);
  const Bvh2 bvh = binned(mesh, 4);
  ASSERT_EQ(bvh.nodes.size(), 1u);
  const GpuBvh2 g = flatten_gpu_bvh2(bvh, tris);
  EXPECT_EQ(g.validate(2), "");
  EXPECT_TRUE(flattening_matches(bvh, g, tris));
  EXPECT_TRUE(flatten_gpu_bvh2(Bvh2{}, tris).nodes.empty());
  EXPECT_EQ(GpuBvh2{}.validate(0), "");
}

// ---- Traversal against naive ---------------------------------------------------------------

/// The host traversal of one configuration over a batch.
template <typename Policy, bool Speculative, bool RuntimeAxis, typename Vote>
void trace_all(const GpuBvh2& g, const RayBatchView& rays, const HitBatchView& hits,
               std::uint8_t* out) {
  trace_batch<Policy, NoCounters>(rays, 0, rays.count, hits, out, nullptr,
                                  [&](RayQuery& q, NoCounters& c) {
    trace_gpu_bvh2_host<Policy, Speculative, RuntimeAxis>(g, q, Vote{}, c);
  });
}

struct Mode {
  const char* name;
  void (*closest)(const GpuBvh2&, const RayBatchView&, const HitBatchView&, std::uint8_t*);
  void (*any)(const GpuBvh2&, const RayBatchView&, const HitBatchView&, std::uint8_t*);
};

template <bool Speculative, bool RuntimeAxis, typename Vote>
Mode mode(const char* name) {
  return {name, &trace_all<ClosestHit, Speculative, RuntimeAxis, Vote>,
          &trace_all<AnyHit, Speculative, RuntimeAxis, Vote>};
}

const Mode modes[] = {
    mode<false, false, LaneVote>("while-while"),
    mode<false, true, LaneVote>("while-while, run-time axis (the device's)"),
    mode<true, false, LaneVote>("speculative, lone lane"),
    mode<true, true, LaneVote>("speculative, lone lane, run-time axis"),
    mode<true, false, BusyWarpVote>("speculative, busy warp"),
    mode<true, true, BusyWarpVote>("speculative, busy warp, run-time axis (the device's)"),
};

void expect_matches_naive(const Mesh& mesh, const RayBatchView& rays, const GpuBvh2& g,
                          const Hits& expected) {
  for (const Mode& m : modes) {
    SCOPED_TRACE(m.name);
    Hits hits(rays.count);
    m.closest(g, rays, hits.view(), nullptr);
    EXPECT_TRUE(hits_match(mesh, rays, expected, hits));
    std::vector<std::uint8_t> out(rays.count, 7);
    m.any(g, rays, {}, out.data());
    EXPECT_TRUE(occluded_match(rays, expected, out));
  }
}

TEST(CudaHostTraversal, MatchesNaiveOnGeneratorScenes) {
  for (const Case& c : cases()) {
    SCOPED_TRACE(c.scene.name);
    const Mesh mesh = c.scene.mesh();
    const std::vector<Triangle> tris = make_triangles(mesh);
    const Hits expected = intersect(Accel::build(mesh, {"naive"}), c.rays.view());
    for (std::uint32_t leaf : {1u, 4u, 13u}) {
      SCOPED_TRACE("max_leaf_size " + std::to_string(leaf));
      expect_matches_naive(mesh, c.rays.view(), flatten_gpu_bvh2(binned(mesh, leaf), tris),
                           expected);
    }
  }
}

TEST(CudaHostTraversal, MatchesNaiveWithScalarIntervalsAndDuplicatedReferences) {
  for (const Case& c : cases()) {
    SCOPED_TRACE(c.scene.name);
    const Mesh mesh = c.scene.mesh();
    const std::vector<Triangle> tris = make_triangles(mesh);
    std::vector<PrimRef> refs = make_prim_refs(triangle_boxes(mesh));
    SpatialSplitConfig config;
    config.alpha = 0.0f;  // split wherever it pays: many duplicated references
    const GpuBvh2 g = flatten_gpu_bvh2(build_spatial_split(refs, tris, config, pool()), tris);
    const Accel naive = Accel::build(mesh, {"naive"});
    const float t0 = 0.25f, t1 = 1.5f;
    const RayBatchView rays = c.rays.view(t0, t1);
    expect_matches_naive(mesh, rays, g, intersect(naive, rays));
  }
}

TEST(CudaHostTraversal, MatchesNaiveOnSharedScenes) {
  bool any = false;
  for (const char* file : {"bunny.ply", "sibenik.ply", "crytek_sponza.ply"}) {
    const auto path = shared_scene_path(file);
    if (!path) continue;
    any = true;
    SCOPED_TRACE(file);
    const Scene scene = load_ply(*path);
    const Mesh mesh = scene.mesh();
    const Rays rays = scene_rays(scene, slow_build ? 150 : 1500, 11);
    const Hits expected = intersect(Accel::build(mesh, {"naive"}), rays.view());
    expect_matches_naive(mesh, rays.view(), flatten_gpu_bvh2(binned(mesh, 4), make_triangles(mesh)),
                         expected);
  }
  if (!any) GTEST_SKIP() << "shared scenes not present at " << HITSCAN_SHARED_SCENES_DIR;
}

TEST(CudaHostTraversal, EmptyTreeMisses) {
  RayQuery q;
  q.org = {0, 0, 0};
  q.dir = {1, 0, 0};
  q.tmin = 0;
  q.tmax = inf;
  NoCounters c;
  trace_gpu_bvh2_host<ClosestHit, true, true>(GpuBvh2{}, q, LaneVote{}, c);
  EXPECT_FALSE(q.found());
}

// ---- Sort key ------------------------------------------------------------------------------

/// The key written the plain way: bit b of dimension k at bit 6 b + 5 - k.
std::uint64_t reference_key(const std::uint32_t q[6]) {
  std::uint64_t key = 0;
  for (int b = 0; b < ray_key_bits; ++b)
    for (int k = 0; k < 6; ++k)
      if ((q[k] >> b) & 1u) key |= std::uint64_t(1) << (6 * b + 5 - k);
  return key;
}

TEST(CudaHostSortKey, IsTheMortonCodeOfTheQuantisedRay) {
  Rng rng(5);
  const Aabb box{{-1, 2, 0}, {3, 2.5f, 10}};
  for (int i = 0; i < 2000; ++i) {
    const Vec3f o = rng.in_box({-2, 1.5f, -1}, {4, 3, 11});  // some outside: clamped
    const Vec3f d = rng.unit_vector() * rng.uniform(0.1f, 10.0f);
    const float len = std::sqrt(dot(d, d));
    const std::uint32_t q[6] = {quantise_key(o.x, -1, 3), quantise_key(o.y, 2, 2.5f),
                                quantise_key(o.z, 0, 10), quantise_key(d.x / len, -1, 1),
                                quantise_key(d.y / len, -1, 1), quantise_key(d.z / len, -1, 1)};
    for (std::uint32_t v : q) ASSERT_LT(v, 1u << ray_key_bits);
    ASSERT_EQ(ray_sort_key(o, d, box), reference_key(q));
  }
}

TEST(CudaHostSortKey, QuantisesClampsAndOrders) {
  EXPECT_EQ(quantise_key(-5.0f, 0.0f, 1.0f), 0u);
  EXPECT_EQ(quantise_key(0.0f, 0.0f, 1.0f), 0u);
  EXPECT_EQ(quantise_key(1.0f, 0.0f, 1.0f), 1023u);
  EXPECT_EQ(quantise_key(7.0f, 0.0f, 1.0f), 1023u);
  EXPECT_EQ(quantise_key(0.5f, 0.0f, 1.0f), 512u);
  EXPECT_EQ(quantise_key(3.0f, 3.0f, 3.0f), 0u);  // flat box: 0/0
  for (int i = 0; i + 1 < 1024; ++i)
    EXPECT_LE(quantise_key(float(i) / 1023.0f, 0, 1), quantise_key(float(i + 1) / 1023.0f, 0, 1));
  // The top bits split the origin's x first: a ray in the upper half of the box in x has a
  // larger key than any in the lower half.
  const Aabb box{{0, 0, 0}, {1, 1, 1}};
  EXPECT_GT(ray_sort_key({0.6f, 0, 0}, {-1, -1, -1}, box), ray_sort_key({0.4f, 1, 1}, {1, 1, 1}, box));
  EXPECT_EQ(ray_sort_key({0, 0, 0}, {-1, -1, -1}, box) >> (6 * ray_key_bits), 0u);
}

// ---- Honest absence ------------------------------------------------------------------------

std::string cuda_reason() {
  for (const auto& [name, why] : structure_availability())
    if (name == "cuda.bvh2") return why;
  ADD_FAILURE() << "cuda.bvh2 is not registered";
  return "";
}

TEST(CudaAvailability, UnavailableIsListedWithItsReasonAndRefusesToBuild) {
  const std::string why = cuda_reason();
  const std::vector<std::string> names = structures();
  const bool listed = std::find(names.begin(), names.end(), "cuda.bvh2") != names.end();
  if (!why.empty()) {
    EXPECT_FALSE(listed) << "structures() lists cuda.bvh2, which is unavailable: " << why;
    EXPECT_TRUE(why.rfind("hitscan was built without CUDA", 0) == 0 ||
                why.rfind("no CUDA device: cudaGetDeviceCount ", 0) == 0)
        << why;
    const Case& c = cases().front();
    try {
      (void)Accel::build(c.scene.mesh(), {"cuda.bvh2"});
      ADD_FAILURE() << "cuda.bvh2 built although unavailable: " << why;
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), ErrorCode::unsupported);
      EXPECT_NE(std::string(e.what()).find("cuda.bvh2"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(why), std::string::npos) << e.what();
    }
  } else {
    EXPECT_TRUE(listed);
  }
  // Every structure() entry is available; every registered name is in the availability list.
  for (const auto& [name, reason] : structure_availability())
    EXPECT_EQ(reason.empty(), std::find(names.begin(), names.end(), name) != names.end()) << name;
}

TEST(CudaAvailability, OnADeviceEveryConfigurationMatchesNaive) {
  if (!cuda_reason().empty()) GTEST_SKIP() << cuda_reason();
  for (const Case& c : cases()) {
    SCOPED_TRACE(c.scene.name);
    const Mesh mesh = c.scene.mesh();
    const Hits expected = intersect(Accel::build(mesh, {"naive"}), c.rays.view());
    for (int k = 0; k < 8; ++k) {
      BuildOptions o;
      o.structure = "cuda.bvh2";
      o.gpu_speculative = k & 1;
      o.gpu_sort_rays = k & 2;
      o.gpu_persistent = k & 4;
      SCOPED_TRACE("speculative " + std::to_string(k & 1) + " sort " + std::to_string(k & 2) +
                   " persistent " + std::to_string(k & 4));
      const Accel accel = Accel::build(mesh, o);
      EXPECT_TRUE(hits_match(mesh, c.rays.view(), expected, intersect(accel, c.rays.view())));
      EXPECT_TRUE(occluded_match(c.rays.view(), expected, occluded(accel, c.rays.view())));
    }
  }
}

}  // namespace
}  // namespace hitscan::test
