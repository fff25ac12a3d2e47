// A fixed pool of worker threads started once per process, and parallel_for over it.
// Several callers (e.g. Python threads querying one scene) may run parallel_for at once: each
// call has its own job state, the calling thread works on its own job too, and the call
// returns when all of its chunks are done. The first exception thrown by a chunk is rethrown
// in the caller.
#pragma once

#include <condition_variable>
#include <cstddef>
#include <deque>
#include <functional>
#include <mutex>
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

 private:
  void worker_loop();
  void submit(std::function<void()> task);

  std::vector<std::thread> workers_;
  std::deque<std::function<void()>> queue_;
  std::mutex mutex_;
  std::condition_variable wake_;
  bool stopping_ = false;
};

/// Effective thread count for a request (0 = all hardware threads).
unsigned resolve_threads(unsigned requested);

}  // namespace hitscan
