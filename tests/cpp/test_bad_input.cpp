// Every bad input gives the right ErrorCode and a message naming the function, the argument
// and the index; nothing is written on a rejected query; and the Accel answers exactly as
// before after each error.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "expect_hits.hpp"
#include "hitscan/accel.hpp"
#include "hitscan/error.hpp"
#include "hitscan/mesh.hpp"
#include "query/memory_check.hpp"
#include "scenes.hpp"

namespace hitscan::test {
namespace {

const float fnan = std::numeric_limits<float>::quiet_NaN();
const double dnan = std::numeric_limits<double>::quiet_NaN();

// Runs f, which must throw hitscan::Error with `code` and a message containing every needle.
void expect_error(const std::function<void()>& f, ErrorCode code,
                  std::initializer_list<std::string> needles) {
  try {
    f();
    ADD_FAILURE() << "no hitscan::Error thrown";
  } catch (const Error& e) {
    EXPECT_EQ(static_cast<int>(e.code()), static_cast<int>(code)) << e.what();
    for (const std::string& n : needles)
      EXPECT_NE(std::string(e.what()).find(n), std::string::npos)
          << "message \"" << e.what() << "\" lacks \"" << n << "\"";
    // hitscan::Error is a std::invalid_argument (bindings map it to ValueError).
    EXPECT_NE(dynamic_cast<const std::invalid_argument*>(&e), nullptr);
  }
}

// Two triangles, four vertices: the rows the index tests point into.
template <typename Real>
std::vector<Real> quad_vertices() {
  return {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0};
}
template <typename Index>
std::vector<Index> quad_faces() {
  return {0, 1, 2, 0, 2, 3};
}

template <typename Real>
class BadVertices : public testing::Test {};
using RealTypes = testing::Types<float, double>;
TYPED_TEST_SUITE(BadVertices, RealTypes);

TYPED_TEST(BadVertices, NonFiniteCoordinates) {
  using Real = TypeParam;
  const auto faces = quad_faces<std::int32_t>();
  for (Real bad : {std::numeric_limits<Real>::quiet_NaN(), std::numeric_limits<Real>::infinity(),
                   -std::numeric_limits<Real>::infinity()}) {
    auto verts = quad_vertices<Real>();
    verts[1] = bad;  // vertices[0, 1]
    expect_error([&] { Mesh::from_arrays(verts.data(), 4, faces.data(), 2, "load()"); },
                 ErrorCode::non_finite, {"load(): ", "vertices[0, 1]"});
    verts = quad_vertices<Real>();
    verts[3 * 3 + 2] = bad;  // vertices[3, 2]
    expect_error([&] { Mesh::from_arrays(verts.data(), 4, faces.data(), 2); },
                 ErrorCode::non_finite, {"vertices[3, 2]"});
  }
}

TEST(BadMesh, DoubleTooLargeForFloat) {
  const auto faces = quad_faces<std::int32_t>();
  for (double big : {1e300, -1e39, 3.5e38}) {
    auto verts = quad_vertices<double>();
    verts[5] = big;  // vertices[1, 2]
    expect_error([&] { Mesh::from_arrays(verts.data(), 4, faces.data(), 2); },
                 ErrorCode::non_finite, {"vertices[1, 2]", "float32"});
  }
  // The largest float is fine.
  auto verts = quad_vertices<double>();
  verts[5] = double(std::numeric_limits<float>::max());
  EXPECT_NO_THROW(Mesh::from_arrays(verts.data(), 4, faces.data(), 2));
}

template <typename Index>
class BadIndices : public testing::Test {};
using IndexTypes = testing::Types<std::int32_t, std::int64_t, std::uint32_t>;
TYPED_TEST_SUITE(BadIndices, IndexTypes);

TYPED_TEST(BadIndices, OutOfRange) {
  using Index = TypeParam;
  const auto verts = quad_vertices<float>();
  std::vector<Index> bad_values{Index(4), Index(1000), std::numeric_limits<Index>::max()};
  if constexpr (std::is_signed_v<Index>) {
    bad_values.push_back(Index(-1));
    bad_values.push_back(std::numeric_limits<Index>::min());
  }
  for (Index bad : bad_values) {
    SCOPED_TRACE(std::to_string(bad));
    auto faces = quad_faces<Index>();
    faces[5] = bad;  // faces[1, 2]
    expect_error([&] { Mesh::from_arrays(verts.data(), 4, faces.data(), 2, "build()"); },
                 ErrorCode::index_out_of_range,
                 {"build(): ", "faces[1, 2]", std::to_string(bad), "4"});
  }
  // Every valid index type gives the same mesh.
  const auto faces = quad_faces<Index>();
  const Mesh m = Mesh::from_arrays(verts.data(), 4, faces.data(), 2);
  EXPECT_EQ(m.faces()[1][2], 3u);
}

TEST(BadMesh, Empty) {
  const auto verts = quad_vertices<float>();
  const auto faces = quad_faces<std::int32_t>();
  expect_error([&] { Mesh::from_arrays(verts.data(), 0, faces.data(), 2); }, ErrorCode::empty_mesh,
               {"0 vertices"});
  expect_error([&] { Mesh::from_arrays(verts.data(), 4, faces.data(), 0); }, ErrorCode::empty_mesh,
               {"0 faces"});
  expect_error([&] { Mesh::from_arrays<float, std::int32_t>(nullptr, 0, nullptr, 0); },
               ErrorCode::empty_mesh, {"0 vertices"});
}

TEST(BadBuild, UnknownStructureAndBadLeafSize) {
  const Mesh mesh = random_soup(10, 1).mesh();
  expect_error([&] { Accel::build(mesh, {"bvh9000"}); }, ErrorCode::unknown_structure,
               {"build()", "bvh9000", "naive"});
  expect_error([&] { Accel::build(mesh, {""}); }, ErrorCode::unknown_structure, {"structure"});
  for (const std::string& name : structures()) {
    SCOPED_TRACE(name);
    expect_error([&] { Accel::build(mesh, {name, 0, 0}); }, ErrorCode::invalid_option,
                 {"build()", "max_leaf_size = 0"});
    expect_error([&] { Accel::build(mesh, {name, 0, 65536}); }, ErrorCode::invalid_option,
                 {"max_leaf_size = 65536"});
  }
}

// The SAH options: each out-of-range value is rejected for every structure (the options are
// validated whichever structure reads them), naming the option and its value.
TEST(BadBuild, BadSahOptions) {
  const Mesh mesh = random_soup(10, 1).mesh();
  const float finf = std::numeric_limits<float>::infinity();
  struct BadOption {
    std::string what;
    std::function<void(BuildOptions&)> set;
    std::vector<std::string> needles;
  };
  const std::vector<BadOption> bad = {
      {"bin_count 0", [](BuildOptions& o) { o.bin_count = 0; }, {"bin_count = 0", "2 <= bin_count"}},
      {"bin_count 1", [](BuildOptions& o) { o.bin_count = 1; }, {"bin_count = 1"}},
      {"bin_count 5000", [](BuildOptions& o) { o.bin_count = 5000; }, {"bin_count = 5000", "4096"}},
      {"bin_count 4097", [](BuildOptions& o) { o.bin_count = 4097; }, {"bin_count = 4097"}},
      {"min_leaf_size 0", [](BuildOptions& o) { o.min_leaf_size = 0; },
       {"min_leaf_size = 0", "max_leaf_size"}},
      {"min_leaf_size > max_leaf_size",
       [](BuildOptions& o) { o.max_leaf_size = 4, o.min_leaf_size = 5; },
       {"min_leaf_size = 5", "(4)"}},
      {"min_leaf_size > default max_leaf_size", [](BuildOptions& o) { o.min_leaf_size = 1000; },
       {"min_leaf_size = 1000"}},
      {"negative traversal_cost", [](BuildOptions& o) { o.traversal_cost = -1.0f; },
       {"traversal_cost = -1", ">= 0"}},
      {"tiny negative traversal_cost", [](BuildOptions& o) { o.traversal_cost = -1e-30f; },
       {"traversal_cost = -1e-30"}},
      {"NaN traversal_cost", [](BuildOptions& o) { o.traversal_cost = fnan; },
       {"traversal_cost = nan"}},
      {"inf traversal_cost", [=](BuildOptions& o) { o.traversal_cost = finf; },
       {"traversal_cost = inf", "finite"}},
      {"-inf traversal_cost", [=](BuildOptions& o) { o.traversal_cost = -finf; },
       {"traversal_cost = -inf"}},
      {"zero intersection_cost", [](BuildOptions& o) { o.intersection_cost = 0.0f; },
       {"intersection_cost = 0", "> 0"}},
      {"negative zero intersection_cost", [](BuildOptions& o) { o.intersection_cost = -0.0f; },
       {"intersection_cost = -0"}},
      {"negative intersection_cost", [](BuildOptions& o) { o.intersection_cost = -2.5f; },
       {"intersection_cost = -2.5"}},
      {"NaN intersection_cost", [](BuildOptions& o) { o.intersection_cost = fnan; },
       {"intersection_cost = nan"}},
      {"inf intersection_cost", [=](BuildOptions& o) { o.intersection_cost = finf; },
       {"intersection_cost = inf"}},
  };
  for (const std::string& name : structures()) {
    for (const BadOption& b : bad) {
      SCOPED_TRACE(name + ": " + b.what);
      BuildOptions o;
      o.structure = name;
      b.set(o);
      std::vector<std::string> needles{"build(): "};
      needles.insert(needles.end(), b.needles.begin(), b.needles.end());
      try {
        Accel::build(mesh, o);
        ADD_FAILURE() << "no hitscan::Error thrown";
      } catch (const Error& e) {
        EXPECT_EQ(static_cast<int>(e.code()), static_cast<int>(ErrorCode::invalid_option))
            << e.what();
        for (const std::string& n : needles)
          EXPECT_NE(std::string(e.what()).find(n), std::string::npos)
              << "message \"" << e.what() << "\" lacks \"" << n << "\"";
      }
    }
  }
}

// The edges of every documented range are accepted, and give valid trees that answer like
// naive.
TEST(BadBuild, EdgesOfTheSahOptionRangesAreAccepted) {
  const Scene scene = random_soup(300, 2);
  const Mesh mesh = scene.mesh();
  const Rays rays = random_rays(scene, 300, 3);
  const Hits expected = intersect(Accel::build(mesh, {"naive"}), rays.view());
  const float fmax = std::numeric_limits<float>::max();
  const std::vector<std::pair<std::string, std::function<void(BuildOptions&)>>> edges = {
      {"bin_count 2", [](BuildOptions& o) { o.bin_count = 2; }},
      {"bin_count 4096", [](BuildOptions& o) { o.bin_count = 4096; }},
      {"min_leaf_size = max_leaf_size = 1", [](BuildOptions& o) { o.min_leaf_size = o.max_leaf_size = 1; }},
      {"min_leaf_size = max_leaf_size = 7", [](BuildOptions& o) { o.min_leaf_size = o.max_leaf_size = 7; }},
      {"max_leaf_size 65535", [](BuildOptions& o) { o.max_leaf_size = 65535; }},
      {"min_leaf_size = max_leaf_size = 65535",
       [](BuildOptions& o) { o.min_leaf_size = o.max_leaf_size = 65535; }},
      {"traversal_cost 0", [](BuildOptions& o) { o.traversal_cost = 0.0f; }},
      {"traversal_cost max float", [=](BuildOptions& o) { o.traversal_cost = fmax; }},
      {"intersection_cost tiny", [](BuildOptions& o) { o.intersection_cost = 1e-30f; }},
      {"intersection_cost denormal", [](BuildOptions& o) { o.intersection_cost = 1e-45f; }},
      {"intersection_cost max float", [=](BuildOptions& o) { o.intersection_cost = fmax; }},
  };
  for (const std::string& name : structures()) {
    for (const auto& [what, set] : edges) {
      SCOPED_TRACE(name + ": " + what);
      BuildOptions o;
      o.structure = name;
      set(o);
      try {
        const Accel accel = Accel::build(mesh, o);
        EXPECT_TRUE(hits_match(mesh, rays.view(), expected, intersect(accel, rays.view())));
        const AccelStats s = accel.stats();
        // BVH leaves obey max_leaf_size; space subdivisions only aim at it (coincident
        // triangles, depth limits and the kd-tree's SAH termination decide there).
        if (name.rfind("bvh", 0) == 0) {
          EXPECT_LE(s.leaf_size_histogram.size(), std::size_t(o.max_leaf_size) + 1);
        }
        EXPECT_EQ(std::isnan(s.sah_cost), traces_batches(name)) << "dacrt stores no tree to cost";
      } catch (const Error& e) {
        ADD_FAILURE() << "rejected: " << e.what();
      }
    }
  }
}

// The presets are valid options: they build, answer like naive, and keep their own limits.
// A build whose estimated peak exceeds the memory available is refused before it starts,
// naming both figures; one within it goes ahead.
TEST(BadBuild, BeyondTheAvailableMemoryIsRefusedWithTheFigures) {
  const std::optional<std::size_t> available = available_memory_bytes();
  ASSERT_TRUE(available.has_value()) << "neither /proc/meminfo nor a cgroup limit was readable";
  EXPECT_GT(*available, 0u);
  EXPECT_NO_THROW(check_build_memory("bvh8", 1000, 270));
  expect_error([] { check_build_memory("bvh8", std::size_t(1) << 40, 256); },
               ErrorCode::out_of_memory,
               {"build(): bvh8 over 1,099,511,627,776 triangles needs about 262144.0 GiB; ",
                " are available"});
  EXPECT_EQ(format_bytes(0x1p30 * 3.1), "3.1 GiB");
  EXPECT_EQ(format_bytes(0x1p20 * 429.2), "429 MiB");
}

TEST(BadBuild, PresetsBuildAndValidate) {
  const Scene scene = random_soup(2000, 4, 0.1f);
  const Mesh mesh = scene.mesh();
  const Rays rays = random_rays(scene, 500, 5);
  const Hits expected = intersect(Accel::build(mesh, {"naive"}), rays.view());
  const std::vector<std::pair<std::string, BuildOptions>> presets = {
      {"fast", BuildOptions::fast()}, {"balanced", BuildOptions::balanced()},
      {"best", BuildOptions::best()}};
  for (const auto& [what, o] : presets) {
    SCOPED_TRACE(what);
    const Accel accel = Accel::build(mesh, o);
    const AccelStats s = accel.stats();
    EXPECT_EQ(s.structure, o.structure);
    EXPECT_GT(s.nodes, 0u) << "a preset picks a BVH";
    EXPECT_LE(s.depth, 64u);
    EXPECT_LE(s.leaf_size_histogram.size(), std::size_t(o.max_leaf_size) + 1);
    EXPECT_TRUE(hits_match(mesh, rays.view(), expected, intersect(accel, rays.view())));
    EXPECT_TRUE(occluded_match(rays.view(), expected, occluded(accel, rays.view())));
  }
  // What the header documents.
  EXPECT_EQ(BuildOptions::fast().bin_count, 8u);
  EXPECT_EQ(BuildOptions::fast().max_leaf_size, 8u);
  EXPECT_EQ(BuildOptions::balanced().structure, BuildOptions{}.structure);
  EXPECT_EQ(BuildOptions::best().structure, "bvh8");
  EXPECT_EQ(BuildOptions::fast().collapse_from, "bvh2.binned");
  EXPECT_EQ(BuildOptions::balanced().collapse_from, "bvh2.optimized");
  EXPECT_EQ(BuildOptions::best().collapse_from, "bvh2.optimized");
  EXPECT_EQ(BuildOptions::best().optimize_from, "bvh2.sbvh");
}

// Queries: each bad ray batch throws before writing anything, and the Accel is unharmed.
class BadRays : public testing::TestWithParam<std::string> {};

TEST_P(BadRays, RejectedAndTheAccelStillAnswers) {
  const Scene scene = random_soup(200, 3);
  const Rays good = random_rays(scene, 16, 4);
  const Accel accel = Accel::build(scene.mesh(), variant_options(GetParam()));
  const Hits before = intersect(accel, good.view());
  const auto before_occ = occluded(accel, good.view());

  struct BadCase {
    std::string what;
    std::function<void(Rays&)> corrupt;
    bool scalar;  // use scalar tmin/tmax (given here) instead of the per-ray arrays
    float t0, t1;
    ErrorCode code;
    std::vector<std::string> needles;
  };
  const std::vector<BadCase> bad_cases = {
      {"NaN origin", [](Rays& r) { r.origins[3 * 2 + 1] = fnan; }, false, 0, 0,
       ErrorCode::non_finite, {"origins[2]"}},
      {"inf origin", [](Rays& r) { r.origins[3 * 5] = inf; }, false, 0, 0, ErrorCode::non_finite,
       {"origins[5]", "inf"}},
      {"NaN direction", [](Rays& r) { r.directions[3 * 1 + 2] = fnan; }, false, 0, 0,
       ErrorCode::non_finite, {"directions[1]"}},
      {"-inf direction", [](Rays& r) { r.directions[3 * 7] = -inf; }, false, 0, 0,
       ErrorCode::non_finite, {"directions[7]"}},
      {"zero direction",
       [](Rays& r) { r.directions[9] = r.directions[10] = r.directions[11] = 0.0f; }, false, 0, 0,
       ErrorCode::invalid_ray, {"directions[3]", "nonzero"}},
      {"negative zero direction",
       [](Rays& r) { r.directions[9] = r.directions[10] = r.directions[11] = -0.0f; }, false, 0,
       0, ErrorCode::invalid_ray, {"directions[3]"}},
      {"negative per-ray tmin", [](Rays& r) { r.tmin[4] = -1.0f; }, false, 0, 0,
       ErrorCode::invalid_ray, {"tmin[4]", "-1"}},
      {"NaN per-ray tmin", [](Rays& r) { r.tmin[6] = fnan; }, false, 0, 0, ErrorCode::invalid_ray,
       {"tmin[6]"}},
      {"negative per-ray tmax", [](Rays& r) { r.tmax[0] = -0.5f; }, false, 0, 0,
       ErrorCode::invalid_ray, {"tmax[0]"}},
      {"NaN per-ray tmax", [](Rays& r) { r.tmax[2] = fnan; }, false, 0, 0, ErrorCode::invalid_ray,
       {"tmax[2]"}},
      {"-inf per-ray tmax", [](Rays& r) { r.tmax[9] = -inf; }, false, 0, 0,
       ErrorCode::invalid_ray, {"tmax[9]"}},
      {"negative scalar tmin", [](Rays&) {}, true, -1e-3f, inf, ErrorCode::invalid_ray,
       {"tmin = -0.001"}},
      {"NaN scalar tmin", [](Rays&) {}, true, fnan, inf, ErrorCode::invalid_ray, {"tmin = nan"}},
      {"negative scalar tmax", [](Rays&) {}, true, 0.0f, -2.0f, ErrorCode::invalid_ray,
       {"tmax = -2"}},
      {"NaN scalar tmax", [](Rays&) {}, true, 0.0f, fnan, ErrorCode::invalid_ray, {"tmax = nan"}},
  };
  for (const BadCase& bc : bad_cases) {
    SCOPED_TRACE(bc.what);
    Rays rays = good;
    bc.corrupt(rays);
    const RayBatchView view = bc.scalar ? rays.view(bc.t0, bc.t1) : rays.view();
    std::vector<std::string> intersect_needles{"intersect(): "}, occluded_needles{"occluded(): "};
    for (const auto& n : bc.needles) intersect_needles.push_back(n), occluded_needles.push_back(n);

    Hits h(rays.size());
    try {
      accel.intersect(view, h.view());
      ADD_FAILURE() << "intersect() accepted it";
    } catch (const Error& e) {
      EXPECT_EQ(static_cast<int>(e.code()), static_cast<int>(bc.code)) << e.what();
      for (const auto& n : intersect_needles)
        EXPECT_NE(std::string(e.what()).find(n), std::string::npos)
            << "message \"" << e.what() << "\" lacks \"" << n << "\"";
    }
    EXPECT_EQ(h.prim, std::vector<std::int32_t>(rays.size(), -2)) << "wrote before throwing";

    std::vector<std::uint8_t> occ(rays.size(), 7);
    try {
      accel.occluded(view, occ.data());
      ADD_FAILURE() << "occluded() accepted it";
    } catch (const Error& e) {
      EXPECT_EQ(static_cast<int>(e.code()), static_cast<int>(bc.code)) << e.what();
      for (const auto& n : occluded_needles)
        EXPECT_NE(std::string(e.what()).find(n), std::string::npos)
            << "message \"" << e.what() << "\" lacks \"" << n << "\"";
    }
    EXPECT_EQ(occ, std::vector<std::uint8_t>(rays.size(), 7)) << "wrote before throwing";

    // The Accel answers exactly as before.
    EXPECT_TRUE(identical(before, intersect(accel, good.view())));
    EXPECT_EQ(before_occ, occluded(accel, good.view()));
  }
}

TEST_P(BadRays, VisibleRejectsBadPointsAndEps) {
  const Scene scene = random_soup(100, 5);
  const Accel accel = Accel::build(scene.mesh(), variant_options(GetParam()));
  std::vector<float> p{0, 0, 0, 0.5f, 0.5f, 0.5f, 1, 1, 1}, q{1, 1, 1, 0, 0, 0, 0.2f, 0.8f, 0.1f};
  std::vector<std::uint8_t> before(3), out(3, 7);
  accel.visible(p.data(), q.data(), 3, 1e-3f, before.data());

  auto bad_p = p;
  bad_p[4] = fnan;
  expect_error([&] { accel.visible(bad_p.data(), q.data(), 3, 0.0f, out.data()); },
               ErrorCode::non_finite, {"visible(): ", "p[1]"});
  auto bad_q = q;
  bad_q[8] = -inf;
  expect_error([&] { accel.visible(p.data(), bad_q.data(), 3, 0.0f, out.data()); },
               ErrorCode::non_finite, {"visible(): ", "q[2]"});
  // Finite points whose difference overflows float: the segment cannot be traced, and the
  // message must name visible()'s own arguments (not the internal directions of occluded()).
  auto far_p = p, far_q = q;
  far_p[6] = -3e38f, far_q[6] = 3e38f;
  expect_error([&] { accel.visible(far_p.data(), far_q.data(), 3, 0.0f, out.data()); },
               ErrorCode::non_finite, {"visible(): ", "q[2] - p[2]"});
  for (float eps : {-0.1f, 1.0f, 2.0f, fnan, inf}) {
    SCOPED_TRACE(eps);
    expect_error([&] { accel.visible(p.data(), q.data(), 3, eps, out.data()); },
                 ErrorCode::invalid_option, {"visible(): ", "eps"});
  }
  EXPECT_EQ(out, std::vector<std::uint8_t>(3, 7)) << "wrote before throwing";
  accel.visible(p.data(), q.data(), 3, 1e-3f, out.data());
  EXPECT_EQ(out, before);
}

// Large batches are checked in parallel chunks and in blocks: a bad value anywhere (inside a
// block, in the last partial block, on chunk and block edges) is found, the lowest chunk's
// error is the one reported, and no answer is written.
TEST(BadRaysLargeBatch, FoundAnywhereAndNothingWritten) {
  const Scene scene = random_soup(300, 7);
  const Rays good = random_rays(scene, 200003, 8);
  const Accel accel = Accel::build(scene.mesh(), {"bvh8"});
  for (const std::size_t at : {std::size_t(0), std::size_t(4095), std::size_t(32768),
                               std::size_t(98304 + 17), std::size_t(200002)}) {
    for (int what = 0; what < 4; ++what) {
      SCOPED_TRACE(std::to_string(at) + " / " + std::to_string(what));
      Rays rays = good;
      std::string needle;
      switch (what) {
        case 0: rays.origins[3 * at + 2] = fnan, needle = "origins[" + std::to_string(at) + "]"; break;
        case 1: rays.directions[3 * at] = inf, needle = "directions[" + std::to_string(at) + "]"; break;
        case 2: rays.tmin[at] = -1.0f, needle = "tmin[" + std::to_string(at) + "]"; break;
        default: rays.tmax[at] = fnan, needle = "tmax[" + std::to_string(at) + "]"; break;
      }
      if (at + 70000 < rays.size()) rays.origins[3 * (at + 70000)] = fnan;  // a later chunk too
      for (unsigned threads : {1u, 0u}) {
        Hits h(rays.size());
        expect_error([&] { accel.intersect(rays.view(), h.view(), {threads}); },
                     what < 2 ? ErrorCode::non_finite : ErrorCode::invalid_ray,
                     {"intersect(): ", needle});
        EXPECT_EQ(h.prim, std::vector<std::int32_t>(rays.size(), -2)) << "wrote before throwing";
      }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(AllStructures, BadRays, testing::ValuesIn(structure_variants()),
                         structure_test_name);

}  // namespace
}  // namespace hitscan::test
