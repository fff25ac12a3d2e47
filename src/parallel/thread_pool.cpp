#include "parallel/thread_pool.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <exception>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>

#if defined(__linux__)
#include <sched.h>
#endif

namespace hitscan {

namespace {

// A cgroup's CPU quota in CPUs, or 0 when there is none: cgroup v2's cpu.max, else v1's cfs
// quota and period.
unsigned cgroup_cpu_quota() {
#if defined(__linux__)
  if (std::ifstream v2("/sys/fs/cgroup/cpu.max"); v2) {
    std::string line;
    std::getline(v2, line);
    return cpus_of_cpu_max(line);
  }
  std::ifstream q("/sys/fs/cgroup/cpu/cpu.cfs_quota_us");
  std::ifstream p("/sys/fs/cgroup/cpu/cpu.cfs_period_us");
  std::string quota, period;
  if (q >> quota && p >> period) return cpus_of_cpu_max(quota + " " + period);
#endif
  return 0;
}

// The CPUs this process may use: those it may run on (taskset, cpusets), capped by a cgroup
// CPU quota (containers), not merely those the machine has.
unsigned usable_cpus() {
  unsigned n = std::max(1u, std::thread::hardware_concurrency());
#if defined(__linux__)
  cpu_set_t set;
  if (sched_getaffinity(0, sizeof set, &set) == 0)
    n = static_cast<unsigned>(std::max(1, CPU_COUNT(&set)));
#endif
  const unsigned quota = cgroup_cpu_quota();
  return quota > 0 ? std::min(n, quota) : n;
}

}  // namespace

unsigned cpus_of_cpu_max(const std::string& cpu_max) {
  std::istringstream in(cpu_max);
  std::string quota;
  double period = 0;
  if (!(in >> quota >> period) || quota == "max" || !(period > 0)) return 0;
  const double q = std::atof(quota.c_str());  // v1 writes -1 for none
  return q > 0 ? static_cast<unsigned>(std::ceil(q / period)) : 0u;
}

std::size_t ThreadPool::queued() {
  std::lock_guard lock(mutex_);
  return queue_.size();
}

ThreadPool& ThreadPool::global() {
  // Never destroyed: at exit a query may still run on another thread (a Python daemon
  // thread), and joining or destroying the workers under it would hang or abort the process.
  // The OS ends the workers with the process.
  static ThreadPool* const pool = new ThreadPool(usable_cpus() - 1);
  return *pool;
}

unsigned resolve_threads(unsigned requested) {
  const unsigned available = ThreadPool::global().max_threads();
  return requested == 0 ? available : std::min(requested, available);
}

ThreadPool::ThreadPool(unsigned workers) {
  for (unsigned i = 0; i < workers; ++i) workers_.emplace_back([this] { worker_loop(); });
}

ThreadPool::~ThreadPool() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  wake_.notify_all();
  for (auto& w : workers_) w.join();
}

void ThreadPool::worker_loop() {
  for (;;) {
    std::function<void()> task;
    {
      std::unique_lock lock(mutex_);
      wake_.wait(lock, [this] { return stopping_ || !queue_.empty(); });
      if (queue_.empty()) return;  // stopping and drained
      task = std::move(queue_.front().run);
      queue_.pop_front();
    }
    task();
  }
}

void ThreadPool::submit(const void* owner, std::function<void()> task) {
  {
    std::lock_guard lock(mutex_);
    queue_.push_back({owner, std::move(task)});
  }
  wake_.notify_one();
}

void ThreadPool::withdraw(const void* owner) {
  std::lock_guard lock(mutex_);
  queue_.erase(std::remove_if(queue_.begin(), queue_.end(),
                              [&](const Queued& q) { return q.owner == owner; }),
               queue_.end());
}

namespace {

// Shared by the caller and the helpers of one parallel_for; helpers that start after the
// work is gone find no chunk and leave, keeping the state alive through the shared_ptr.
struct Job {
  std::function<void(std::size_t, std::size_t)> body;
  std::size_t count = 0, grain = 1, chunks = 0;
  std::atomic<std::size_t> next{0};
  std::atomic<std::size_t> done{0};
  std::atomic<bool> failed{false};  // read by every chunk; `error` only under `mutex`
  std::mutex mutex;
  std::condition_variable finished;
  std::exception_ptr error;

  void work() {
    for (;;) {
      const std::size_t chunk = next.fetch_add(1);
      if (chunk >= chunks) return;
      try {
        // After a failure the remaining chunks are only counted: the call rethrows anyway.
        if (!failed.load(std::memory_order_relaxed))
          body(chunk * grain, std::min(count, (chunk + 1) * grain));
      } catch (...) {
        std::lock_guard lock(mutex);
        if (!error) error = std::current_exception();
        failed.store(true, std::memory_order_relaxed);
      }
      if (done.fetch_add(1) + 1 == chunks) {
        std::lock_guard lock(mutex);
        finished.notify_all();
      }
    }
  }
};

}  // namespace

void ThreadPool::parallel_for(std::size_t count, std::size_t grain, unsigned threads,
                              const std::function<void(std::size_t, std::size_t)>& body) {
  if (count == 0) return;
  grain = std::max<std::size_t>(grain, 1);
  const std::size_t chunks = (count + grain - 1) / grain;
  threads = std::min<unsigned>(threads == 0 ? max_threads() : std::min(threads, max_threads()),
                               static_cast<unsigned>(std::min<std::size_t>(chunks, 1u << 16)));
  if (threads <= 1) {
    body(0, count);  // no job state, no locks: the common case for small batches
    return;
  }
  auto job = std::make_shared<Job>();
  job->body = body;
  job->count = count;
  job->grain = grain;
  job->chunks = chunks;
  for (unsigned i = 1; i < threads; ++i) submit(job.get(), [job] { job->work(); });
  job->work();
  withdraw(job.get());  // every chunk is taken: helpers not yet started would find none
  {
    std::unique_lock lock(job->mutex);
    job->finished.wait(lock, [&] { return job->done.load() == job->chunks; });
  }
  if (job->error) std::rethrow_exception(job->error);
}

void ThreadPool::run_all(std::vector<std::function<void()>>& tasks, unsigned threads) {
  parallel_for(tasks.size(), 1, threads, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) tasks[i]();
  });
}

// ---- TaskGroup ------------------------------------------------------------------------

struct TaskGroup::Task {
  const std::function<void()>* body = nullptr;
  bool done = false;  // under State::mutex
  std::exception_ptr error;
};

struct TaskGroup::State {
  std::mutex mutex;
  std::condition_variable changed;  // a task was queued or finished, or the group closed
  std::deque<Task*> queue;
  bool closing = false;
  unsigned inside = 0;  // workers currently in help()

  // A worker's life in the group: take tasks until it closes.
  void help() {
    std::unique_lock lock(mutex);
    if (closing) return;
    ++inside;
    for (;;) {
      changed.wait(lock, [&] { return closing || !queue.empty(); });
      if (queue.empty()) break;
      Task* t = queue.front();
      queue.pop_front();
      lock.unlock();
      run(*t);
      lock.lock();
    }
    --inside;
    changed.notify_all();
  }

  void run(Task& t) {
    try {
      (*t.body)();
    } catch (...) {
      t.error = std::current_exception();
    }
    std::lock_guard lock(mutex);
    t.done = true;
    changed.notify_all();
  }
};

TaskGroup::TaskGroup(ThreadPool& pool, unsigned threads)
    : pool_(pool),
      state_(std::make_shared<State>()),
      threads_(threads == 0 ? pool.max_threads() : std::min(threads, pool.max_threads())) {
  for (unsigned i = 1; i < threads_; ++i)
    pool.submit(state_.get(), [state = state_] { state->help(); });
}

TaskGroup::~TaskGroup() {
  pool_.withdraw(state_.get());  // workers that never joined leave no task behind
  std::unique_lock lock(state_->mutex);
  state_->closing = true;
  state_->changed.notify_all();
  // Workers that have not started yet find the group closed and leave at once.
  state_->changed.wait(lock, [&] { return state_->inside == 0; });
}

void TaskGroup::run_task(Task& t) { state_->run(t); }

void TaskGroup::fork_join(const std::function<void()>& a, const std::function<void()>& b) {
  if (threads_ <= 1) {  // in order, b even when a throws, as on several threads
    std::exception_ptr error;
    try {
      a();
    } catch (...) {
      error = std::current_exception();
    }
    b();
    if (error) std::rethrow_exception(error);
    return;
  }
  State& s = *state_;
  Task forked;
  forked.body = &b;
  {
    std::lock_guard lock(s.mutex);
    s.queue.push_back(&forked);
  }
  s.changed.notify_one();
  std::exception_ptr error;
  try {
    a();
  } catch (...) {
    error = std::current_exception();
  }
  std::unique_lock lock(s.mutex);
  // Not taken yet: run it here (every task forked after it by this thread has been joined).
  const auto it = std::find(s.queue.begin(), s.queue.end(), &forked);
  if (it != s.queue.end()) {
    s.queue.erase(it);
    lock.unlock();
    run_task(forked);
    lock.lock();
  }
  // Taken by another member: help with whatever is queued until it is done.
  while (!forked.done) {
    if (s.queue.empty()) {
      s.changed.wait(lock, [&] { return forked.done || !s.queue.empty(); });
      continue;
    }
    Task* t = s.queue.front();
    s.queue.pop_front();
    lock.unlock();
    run_task(*t);
    lock.lock();
  }
  lock.unlock();
  if (error) std::rethrow_exception(error);
  if (forked.error) std::rethrow_exception(forked.error);
}

void TaskGroup::parallel_for(std::size_t count, std::size_t grain,
                             const std::function<void(std::size_t, std::size_t)>& body) {
  grain = std::max<std::size_t>(grain, 1);
  // Halves until a range is one chunk: [begin, end) in whole chunks but the last.
  const std::function<void(std::size_t, std::size_t)> split = [&](std::size_t begin,
                                                                  std::size_t end) {
    if (threads_ <= 1 || end - begin <= grain) return body(begin, end);
    const std::size_t chunks = (end - begin + grain - 1) / grain;
    const std::size_t mid = begin + chunks / 2 * grain;
    fork_join([&] { split(begin, mid); }, [&] { split(mid, end); });
  };
  if (count > 0) split(0, count);
}

}  // namespace hitscan
