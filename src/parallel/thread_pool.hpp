// A fixed pool of worker threads started once per process, and parallel_for over it.
// Several callers (e.g. Python threads querying one scene) may run parallel_for at once: each
// call has its own job state, the calling thread works on its own job too, and the call
// returns when all of its chunks are done. The first exception thrown by a chunk is rethrown
// in the caller.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstddef>
#include <deque>
#include <exception>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace hitscan {

class ThreadPool {
 public:
  /// The process-wide pool: one worker per usable CPU but one (the caller is the last).
  static ThreadPool& global();

  explicit ThreadPool(unsigned workers);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  /// Threads a call may use at most: workers + the caller.
  unsigned max_threads() const { return static_cast<unsigned>(workers_.size()) + 1; }

  /// Runs body(begin, end) over [0, count) in chunks of `grain` items, on up to `threads`
  /// threads (0 = all). Blocks until every chunk has run.
  void parallel_for(std::size_t count, std::size_t grain, unsigned threads,
                    const std::function<void(std::size_t, std::size_t)>& body);

  /// Runs each task, in parallel when threads allow, and waits for all of them.
  void run_all(std::vector<std::function<void()>>& tasks, unsigned threads);

  /// Tasks waiting for a worker (for tests: calls withdraw the helpers they no longer need).
  std::size_t queued();

 private:
  friend class TaskGroup;
  // A queued task and the call it helps (a parallel_for's job, a TaskGroup), so that the call
  // can withdraw the helpers that have not started when it no longer needs them.
  struct Queued {
    const void* owner;
    std::function<void()> run;
  };
  void worker_loop();
  void submit(const void* owner, std::function<void()> task);
  void withdraw(const void* owner);

  std::vector<std::thread> workers_;
  std::deque<Queued> queue_;
  std::mutex mutex_;
  std::condition_variable wake_;
  bool stopping_ = false;
};

/// Fork-join parallelism for recursive builders, on up to `threads` threads: the caller and
/// threads - 1 pool workers, which stay in the group until it is destroyed. Forked tasks go
/// to one list that every member takes from, oldest (largest subtree) first, and a thread
/// that waits for a task it forked runs other tasks meanwhile: no member idles while work is
/// queued, however unequal the halves of a split (parallel_for's caller would block). A
/// group whose workers are busy elsewhere still finishes: the caller then does everything.
class TaskGroup {
 public:
  TaskGroup(ThreadPool& pool, unsigned threads);
  ~TaskGroup();
  TaskGroup(const TaskGroup&) = delete;
  TaskGroup& operator=(const TaskGroup&) = delete;

  /// Members of the group (1: everything runs inline, in order).
  unsigned threads() const { return threads_; }

  /// Runs a and b, b possibly on another member; returns when both are done. An exception
  /// of either is rethrown here (a's first).
  void fork_join(const std::function<void()>& a, const std::function<void()>& b);

  /// body(begin, end) over [0, count) in chunks of about `grain` items (at least one),
  /// split in halves through fork_join.
  void parallel_for(std::size_t count, std::size_t grain,
                    const std::function<void(std::size_t, std::size_t)>& body);

 private:
  struct Task;
  struct State;
  void run_task(Task& t);
  ThreadPool& pool_;
  std::shared_ptr<State> state_;
  unsigned threads_;
};

/// Effective thread count for a request (0 = all usable CPUs).
unsigned resolve_threads(unsigned requested);

/// The CPUs a cgroup CPU quota allows, rounded up (2.5 CPUs: 3), or 0 for no quota, from
/// cgroup v2's cpu.max line ("max 100000", "250000 100000") or v1's "quota period" (quota -1:
/// none). The pool's size is the smaller of this and the CPUs the process may run on.
unsigned cpus_of_cpu_max(const std::string& cpu_max);

}  // namespace hitscan
