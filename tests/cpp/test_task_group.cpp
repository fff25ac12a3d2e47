// TaskGroup (parallel/thread_pool.hpp), the fork-join of the recursive builders: every task
// runs exactly once whatever the thread count, joins wait for their tasks, nested forks and
// unequal halves finish, exceptions reach the joining caller, and a group on a pool whose
// workers are all busy still completes on the caller alone. The pool itself: calls withdraw
// the helpers they no longer need, and its size honours cgroup CPU quotas.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdint>
#include <functional>
#include <stdexcept>
#include <thread>
#include <vector>

#include "parallel/thread_pool.hpp"

namespace hitscan::test {
namespace {

// Sum of [begin, end) by recursive halving through fork_join, down to single items.
std::uint64_t forked_sum(TaskGroup& g, std::uint64_t begin, std::uint64_t end,
                         std::atomic<int>& calls) {
  ++calls;
  if (end - begin == 1) return begin;
  const std::uint64_t mid = begin + (end - begin) / 3 + 1;  // unequal halves on purpose
  std::uint64_t left = 0, right = 0;
  g.fork_join([&] { left = forked_sum(g, begin, mid, calls); },
              [&] { right = forked_sum(g, mid, end, calls); });
  return left + right;
}

TEST(TaskGroup, NestedForksRunEveryTaskOnce) {
  ThreadPool pool(3);
  for (unsigned threads : {1u, 2u, 4u, 0u}) {
    SCOPED_TRACE("threads " + std::to_string(threads));
    TaskGroup g(pool, threads);
    EXPECT_EQ(g.threads(), threads == 0 ? 4u : threads);
    std::atomic<int> calls{0};
    const std::uint64_t n = 5000;
    EXPECT_EQ(forked_sum(g, 0, n, calls), n * (n - 1) / 2);
    EXPECT_EQ(calls.load(), int(2 * n - 1));  // one call per node of the recursion tree
  }
}

TEST(TaskGroup, ParallelForCoversTheRangeOnce) {
  ThreadPool pool(2);
  for (unsigned threads : {1u, 3u}) {
    for (std::size_t count : {0u, 1u, 7u, 1000u, 1025u}) {
      for (std::size_t grain : {1u, 16u, 5000u}) {
        TaskGroup g(pool, threads);
        std::vector<std::atomic<int>> seen(count);
        std::atomic<int> chunks{0};
        g.parallel_for(count, grain, [&](std::size_t b, std::size_t e) {
          ++chunks;
          EXPECT_LT(b, e);
          // Chunks start on a multiple of the grain, as the builders' per-chunk bins assume.
          if (threads > 1) {
            EXPECT_EQ(b % grain, 0u);
          }
          for (std::size_t i = b; i < e; ++i) ++seen[i];
        });
        for (std::size_t i = 0; i < count; ++i) ASSERT_EQ(seen[i].load(), 1) << i;
        if (threads > 1 && count > 0) {
          EXPECT_EQ(chunks.load(), int((count + grain - 1) / grain));
        }
      }
    }
  }
}

TEST(TaskGroup, UsesOtherThreads) {
  ThreadPool pool(1);
  TaskGroup g(pool, 2);
  std::atomic<bool> b_started{false};
  std::thread::id a_thread, b_thread;
  // a waits until b has started elsewhere: only another member can run b meanwhile.
  g.fork_join(
      [&] {
        a_thread = std::this_thread::get_id();
        while (!b_started.load()) std::this_thread::yield();
      },
      [&] {
        b_thread = std::this_thread::get_id();
        b_started = true;
      });
  EXPECT_NE(a_thread, b_thread);
}

TEST(TaskGroup, ExceptionsReachTheJoin) {
  ThreadPool pool(2);
  for (unsigned threads : {1u, 3u}) {
    TaskGroup g(pool, threads);
    std::atomic<bool> other_ran{false};
    EXPECT_THROW(g.fork_join([&] { other_ran = true; }, [] { throw std::runtime_error("b"); }),
                 std::runtime_error);
    EXPECT_TRUE(other_ran.load());
    other_ran = false;
    EXPECT_THROW(g.fork_join([] { throw std::runtime_error("a"); }, [&] { other_ran = true; }),
                 std::runtime_error);
    EXPECT_TRUE(other_ran.load());  // the join still waited for b
    // The group is still usable afterwards.
    std::atomic<int> calls{0};
    EXPECT_EQ(forked_sum(g, 0, 100, calls), 4950u);
  }
}

// Holds the only worker of a one-worker pool (and a thread of its own) with a job that spins
// until destroyed: every worker request made meanwhile waits in the queue.
class BusyWorker {
 public:
  explicit BusyWorker(ThreadPool& pool)
      : blocker_([this, &pool] {
          pool.parallel_for(2, 1, 2, [this](std::size_t, std::size_t) {
            ++spinning_;
            while (!release_.load()) std::this_thread::yield();
          });
        }) {
    while (spinning_.load() < 2) std::this_thread::yield();
  }
  ~BusyWorker() {
    release_ = true;
    blocker_.join();
  }

 private:
  std::atomic<bool> release_{false};
  std::atomic<int> spinning_{0};
  std::thread blocker_;  // last: started once the flags exist
};

TEST(TaskGroup, FinishesWhenThePoolIsBusy) {
  ThreadPool pool(1);
  const BusyWorker busy(pool);
  TaskGroup g(pool, 2);
  std::atomic<int> calls{0};
  EXPECT_EQ(forked_sum(g, 0, 2000, calls), 1999000u);
}

TEST(ThreadPool, CallsWithdrawTheHelpersTheyNoLongerNeed) {
  ThreadPool pool(1);
  const BusyWorker busy(pool);  // every helper request below stays queued unless withdrawn
  for (int k = 0; k < 100; ++k) {
    std::atomic<int> sum{0};
    pool.parallel_for(64, 1, 2, [&](std::size_t b, std::size_t e) { sum += int(e - b); });
    EXPECT_EQ(sum.load(), 64);
    TaskGroup group(pool, 2);
    group.fork_join([] {}, [] {});
  }
  EXPECT_EQ(pool.queued(), 0u);
}

TEST(ThreadPool, ReadsCgroupCpuQuotas) {
  EXPECT_EQ(cpus_of_cpu_max("max 100000"), 0u);
  EXPECT_EQ(cpus_of_cpu_max("200000 100000"), 2u);
  EXPECT_EQ(cpus_of_cpu_max("250000 100000"), 3u);  // rounded up
  EXPECT_EQ(cpus_of_cpu_max("50000 100000"), 1u);
  EXPECT_EQ(cpus_of_cpu_max("-1 100000"), 0u);  // cgroup v1: no quota
  EXPECT_EQ(cpus_of_cpu_max(""), 0u);
  EXPECT_EQ(cpus_of_cpu_max("garbage"), 0u);
  EXPECT_GE(resolve_threads(0), 1u);
}

}  // namespace
}  // namespace hitscan::test
