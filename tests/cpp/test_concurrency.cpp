// Several caller threads at once on shared state: queries on one Accel (each also split over
// the global thread pool), its first stats() (EPO, computed once), and builds of other Accels
// through the same pool. The answers must be those of one caller alone. The ThreadSanitizer
// build (preset tsan) compiles this file with the thread-pool and interruption tests, so that
// a data race fails CI even where the answers happen to come out right.
#include <gtest/gtest.h>

#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include "expect_hits.hpp"
#include "hitscan/accel.hpp"
#include "scenes.hpp"

namespace hitscan::test {
namespace {

// One per kind of per-query state: the wide kernels and packets, the binary tree, the kd-tree's
// and the octree's mailboxes, dacrt's per-batch buffers.
class Concurrency : public testing::TestWithParam<std::string> {};

TEST_P(Concurrency, CallersOnOneAccelGetTheAnswersOfOneCaller) {
  const Scene scene = random_soup(3000, 61);
  const Mesh mesh = scene.mesh();
  const Rays rays = random_rays(scene, 2000, 62);
  BuildOptions options;
  options.structure = GetParam();
  const Accel accel = Accel::build(mesh, options);
  const Hits expected = intersect(Accel::build(mesh, {"naive"}), rays.view(), {1});
  const auto expected_occ = occluded(Accel::build(mesh, {"naive"}), rays.view(), {1});

  constexpr int callers = 4;
  std::vector<Hits> got(callers);
  std::vector<std::vector<std::uint8_t>> got_occ(callers);
  std::vector<double> epo(callers);  // compared bitwise (NaN where undefined)
  std::vector<std::size_t> rebuilt_nodes(callers);
  std::vector<std::thread> threads;
  for (int k = 0; k < callers; ++k) {
    threads.emplace_back([&, k] {
      const std::size_t i = std::size_t(k);
      // Mixed thread counts: some callers split their batch over the pool, some do not.
      got[i] = intersect(accel, rays.view(), {unsigned(k % 2 == 0 ? 0 : 1)});
      epo[i] = accel.stats().epo;
      got_occ[i] = occluded(accel, rays.view(), {0});
      rebuilt_nodes[i] = Accel::build(mesh, options).stats().nodes;
    });
  }
  for (auto& t : threads) t.join();
  for (int k = 0; k < callers; ++k) {
    const std::size_t i = std::size_t(k);
    EXPECT_TRUE(hits_match(mesh, rays.view(), expected, got[i])) << "caller " << k;
    EXPECT_EQ(expected_occ, got_occ[i]) << "caller " << k;
    EXPECT_EQ(std::memcmp(&epo[i], &epo[0], sizeof(double)), 0) << "caller " << k;
    EXPECT_EQ(rebuilt_nodes[i], accel.stats().nodes) << "caller " << k;
  }
}

INSTANTIATE_TEST_SUITE_P(PerQueryState, Concurrency,
                         testing::Values("bvh8", "bvh4", "bvh2.optimized", "kdtree.sah", "octree",
                                         "dacrt"),
                         [](const testing::TestParamInfo<std::string>& param) {
                           std::string name = param.param;
                           for (char& c : name)
                             if (c == '.') c = '_';
                           return name;
                         });

}  // namespace
}  // namespace hitscan::test
