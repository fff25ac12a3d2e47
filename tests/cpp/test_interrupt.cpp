// Stopping long calls (Interrupt, hitscan/options.hpp): a query or a build stops within a
// fraction of a second of its stop flag being set from another thread or of its poll
// callback saying so, throws Error(interrupted), and leaves the structure usable; the poll
// runs only on the calling thread.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "expect_hits.hpp"
#include "hitscan/accel.hpp"
#include "hitscan/error.hpp"
#include "builders/binned_sah.hpp"
#include "builders/prim_ref.hpp"
#include "optimize/reinsertion.hpp"
#include "parallel/thread_pool.hpp"
#include "scenes.hpp"

namespace hitscan::test {
namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

// Runs call() with `interrupt` stopped from another thread after `delay`; returns the
// seconds from the stop to the Error(interrupted) that call() must throw.
template <typename Call>
double seconds_to_stop(Interrupt& interrupt, std::chrono::milliseconds delay, Call call) {
  Clock::time_point stopped_at{};
  std::thread stopper([&] {
    std::this_thread::sleep_for(delay);
    stopped_at = Clock::now();
    interrupt.stop = true;
  });
  bool threw = false;
  try {
    call();
  } catch (const Error& e) {
    threw = e.code() == ErrorCode::interrupted;
    EXPECT_NE(std::string(e.what()).find("interrupted"), std::string::npos) << e.what();
  }
  stopper.join();
  EXPECT_TRUE(threw) << "the call finished before it was stopped, or threw something else";
  return seconds_since(stopped_at);
}

// Enough rays that a query takes seconds (the stop comes after 100 ms).
Rays many_rays(const Scene& scene, std::size_t copies) {
  const Rays base = random_rays(scene, 20000, 7);
  Rays out;
  for (std::size_t c = 0; c < copies; ++c) out.append(base);
  return out;
}

TEST(Interrupt, QueryStopsSoonAfterTheFlagOnAnyThreadCount) {
  const Scene scene = random_soup(20000, 3);
  const Accel accel = Accel::build(scene.mesh(), {"bvh8"});
  const Rays rays = many_rays(scene, slow_build ? 60 : 400);  // 1.2M / 8M rays
  for (unsigned threads : {1u, 0u}) {
    SCOPED_TRACE("threads " + std::to_string(threads));
    Interrupt interrupt;
    Hits hits(rays.size());
    const double late = seconds_to_stop(interrupt, std::chrono::milliseconds(100), [&] {
      accel.intersect(rays.view(), hits.view(), {threads, &interrupt});
    });
    EXPECT_LT(late, 0.5 * time_scale);
    // Still usable, with the same answers as an uninterrupted query.
    const Rays few = random_rays(scene, 500, 9);
    EXPECT_TRUE(identical(intersect(accel, few.view()),
                          intersect(Accel::build(scene.mesh(), {"bvh8"}), few.view())));
  }
}

TEST(Interrupt, PollRunsOnTheCallingThreadOnly) {
  const Scene scene = random_soup(20000, 3);
  const Accel accel = Accel::build(scene.mesh(), {"bvh2.binned"});
  const Rays rays = many_rays(scene, slow_build ? 60 : 200);
  Interrupt interrupt;
  const std::thread::id caller = std::this_thread::get_id();
  std::atomic<int> polls{0}, elsewhere{0};
  const Clock::time_point start = Clock::now();
  // Stops at the third poll once 0.1 s have passed: on a loaded machine the first poll can
  // come later than that (the rays are checked first), and must not be the only one.
  interrupt.poll = [&] {
    ++polls;
    if (std::this_thread::get_id() != caller) ++elsewhere;
    return polls >= 3 && seconds_since(start) > 0.1 * time_scale;
  };
  std::vector<std::uint8_t> out(rays.size());
  EXPECT_THROW(accel.occluded(rays.view(), out.data(), {0, &interrupt}), Error);
  EXPECT_LT(seconds_since(start), 0.6 * time_scale);
  EXPECT_GE(polls.load(), 2);
  EXPECT_EQ(elsewhere.load(), 0);
  // A poll that never asks to stop lets the query finish with the uninterrupted answers.
  interrupt.stop = false;
  interrupt.poll = [] { return false; };
  const Rays few = random_rays(scene, 2000, 9);
  std::vector<std::uint8_t> polled(few.size());
  accel.occluded(few.view(), polled.data(), {0, &interrupt});
  EXPECT_EQ(polled, occluded(accel, few.view()));
}

TEST(Interrupt, StoppedBeforeTheCallThrowsAtOnceAndWritesLittle) {
  const Scene scene = random_soup(2000, 3);
  const Accel accel = Accel::build(scene.mesh(), {"bvh8"});
  const Rays rays = random_rays(scene, 100000, 5);
  Interrupt interrupt;
  interrupt.stop = true;
  Hits hits(rays.size());
  EXPECT_THROW(accel.intersect(rays.view(), hits.view(), {1, &interrupt}), Error);
  std::size_t written = 0;
  for (std::size_t i = 0; i < rays.size(); ++i) written += hits.prim[i] != -2;
  EXPECT_EQ(written, 0u);
}

// Every long builder checks: the binned SAH, SBVH, the kd-tree, the median and full-sweep
// builders (and, below, reinsertion).
TEST(Interrupt, BuildsStopSoonAfterTheFlag) {
  const Scene scene = random_soup(slow_build ? 30000 : 200000, 4, 0.05f);
  const Mesh mesh = scene.mesh();
  for (const char* structure :
       {"bvh2.binned", "bvh2.sbvh", "kdtree.sah", "bvh2.median", "bvh2.sweep", "bvh8", "octree"}) {
    SCOPED_TRACE(structure);
    Interrupt interrupt;
    BuildOptions options;
    options.structure = structure;
    options.interrupt = &interrupt;
    // Stopped right away: each builder checks at its first large node, after the set-up it
    // cannot interrupt (the kd-tree's and the full sweep's sorts: ~0.2 s here).
    const double late = seconds_to_stop(interrupt, std::chrono::milliseconds(0), [&] {
      (void)Accel::build(mesh, options);
    });
    EXPECT_LT(late, 1.0 * time_scale);
  }
}

// bvh2.optimized stops in its first builder above when stopped at once; here the reinsertion
// itself, on a finished tree.
TEST(Interrupt, ReinsertionStops) {
  const Scene scene = random_soup(20000, 4, 0.05f);
  std::vector<PrimRef> refs = make_prim_refs(scene.mesh());
  const Bvh2 bvh = build_binned_sah(refs, {}, ThreadPool::global());
  Interrupt interrupt;
  interrupt.stop = true;
  ReinsertionConfig config;
  config.interrupt = &interrupt;
  EXPECT_THROW((void)optimize_reinsertion(bvh, config, ThreadPool::global()), Error);
  interrupt.stop = false;  // the same config, not stopped: runs to the end
  EXPECT_NO_THROW((void)optimize_reinsertion(bvh, config, ThreadPool::global()));
}

// The first stats() computes EPO, seconds on large trees: it stops too, caches nothing, and
// the next call computes the same figures as an uninterrupted one.
TEST(Interrupt, FirstStatsStopsAndCachesNothing) {
  const Scene scene = random_soup(slow_build ? 20000 : 200000, 8, 0.02f);
  const Accel accel = Accel::build(scene.mesh(), {"bvh2.binned"});
  Interrupt interrupt;
  interrupt.stop = true;
  try {
    (void)accel.stats(&interrupt);
    ADD_FAILURE() << "stats() ran to the end though stopped";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::interrupted);
    EXPECT_NE(std::string(e.what()).find("stats()"), std::string::npos) << e.what();
  }
  const double epo = accel.stats().epo;
  EXPECT_GT(epo, 0.0);
  EXPECT_EQ(epo, Accel::build(scene.mesh(), {"bvh2.binned"}).stats().epo);
  // Stopped a quarter of the way through (timed on a twin, since a finished call caches its
  // figures), at most 50 ms in: a fast machine computes these stats in well under 50 ms.
  const Accel twin = Accel::build(scene.mesh(), {"bvh2.binned"});
  const Clock::time_point start = Clock::now();
  (void)twin.stats();
  const auto quarter = std::chrono::milliseconds(
      std::min<long long>(50, static_cast<long long>(seconds_since(start) * 250.0)));
  const Accel fresh = Accel::build(scene.mesh(), {"bvh2.binned"});
  Interrupt later;
  const double late = seconds_to_stop(later, quarter, [&] { (void)fresh.stats(&later); });
  EXPECT_LT(late, 0.5 * time_scale);
}

// Interrupt::progress: each stage of a build is heard in order, on the calling thread, with
// shares that start at 0 (the root's check), never fall and end at exactly 1.
TEST(Progress, EachBuilderReportsItsStagesInOrderOnTheCallingThread) {
  const Scene scene = random_soup(slow_build ? 10000 : 40000, 5, 0.02f);
  struct Case {
    BuildOptions options;
    std::vector<std::string> stages;
  };
  std::vector<Case> cases;
  for (const char* name : {"bvh2.median", "bvh2.sweep", "bvh2.binned", "bvh2.sbvh", "kdtree.sah",
                           "octree"}) {
    BuildOptions o;
    o.structure = name;
    cases.push_back({o, {name}});
  }
  BuildOptions optimized;
  optimized.structure = "bvh2.optimized";
  optimized.optimize_iterations = 3;  // a known end: shares of 3 iterations
  cases.push_back({optimized, {"bvh2.binned", "bvh2.optimized"}});
  BuildOptions wide;  // the default: optimised until it converges, so -1 until the end
  cases.push_back({wide, {"bvh2.binned", "bvh2.optimized"}});

  for (const Case& c : cases) {
    for (unsigned threads : {1u, 0u}) {
      SCOPED_TRACE(c.options.structure + ", threads " + std::to_string(threads));
      struct Report {
        std::string stage;
        double done;
        std::thread::id thread;
      };
      std::vector<Report> reports;  // written by the calling thread only
      Interrupt interrupt;
      interrupt.progress = [&](const char* stage, double done) {
        reports.push_back({stage, done, std::this_thread::get_id()});
      };
      BuildOptions o = c.options;
      o.threads = threads;
      o.interrupt = &interrupt;
      (void)Accel::build(scene.mesh(), o);

      std::vector<std::string> stages;
      for (const Report& r : reports) {
        EXPECT_EQ(r.thread, std::this_thread::get_id());
        if (stages.empty() || stages.back() != r.stage) stages.push_back(r.stage);
      }
      EXPECT_EQ(stages, c.stages);  // in order, each heard once as a run
      for (std::size_t i = 0; i < reports.size(); ++i) {
        const Report& r = reports[i];
        const bool last_of_stage = i + 1 == reports.size() || reports[i + 1].stage != r.stage;
        const bool first_of_stage = i == 0 || reports[i - 1].stage != r.stage;
        if (last_of_stage) {
          EXPECT_EQ(r.done, 1.0) << r.stage;
          continue;
        }
        if (c.options.optimize_iterations == 0 && r.stage == "bvh2.optimized") {
          EXPECT_EQ(r.done, -1.0);
          continue;
        }
        if (first_of_stage) {
          EXPECT_EQ(r.done, 0.0) << r.stage;
        } else {
          EXPECT_GE(r.done, reports[i - 1].done) << r.stage;
        }
        EXPECT_GE(r.done, 0.0);
        EXPECT_LT(r.done, 1.0);
      }
    }
  }
}

// A progress callback that throws ends the build with its exception, and nothing is left.
TEST(Progress, ACallbackThatThrowsEndsTheBuild) {
  const Scene scene = random_soup(20000, 6);
  Interrupt interrupt;
  interrupt.progress = [](const char*, double) { throw std::runtime_error("enough"); };
  BuildOptions o;
  o.interrupt = &interrupt;
  EXPECT_THROW((void)Accel::build(scene.mesh(), o), std::runtime_error);
  interrupt.progress = nullptr;
  EXPECT_NO_THROW((void)Accel::build(scene.mesh(), o));
}

}  // namespace
}  // namespace hitscan::test
