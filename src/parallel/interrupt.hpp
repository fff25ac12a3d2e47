// The check a long build or query makes between pieces of work against the caller's
// Interrupt (hitscan/options.hpp): its stop flag from any thread; its poll and progress
// callbacks only on the thread that made the call (a Python signal check must run there) and
// at most every 20 ms, so that they cost nothing measurable.
#pragma once

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstddef>
#include <string>
#include <thread>

#include "hitscan/error.hpp"
#include "hitscan/options.hpp"

namespace hitscan {

/// Builders check at the nodes of at least this many primitives: the work below one such
/// node takes well under a millisecond, and the checks cost nothing measurable.
inline constexpr std::size_t interrupt_node_size = 1024;

class InterruptCheck {
 public:
  /// `where` names the call in the error, e.g. "intersect()"; `interrupt` may be null. A
  /// build stage also gives its name and its amount of work, in whatever unit it credits with
  /// done() (triangles, references, volume, iterations); 0 when it cannot tell.
  InterruptCheck(Interrupt* interrupt, const char* where, const char* stage = nullptr,
                 double work = 0)
      : interrupt_(interrupt), where_(where), stage_(stage), work_(work),
        caller_(std::this_thread::get_id()) {}

  /// True once the call must stop. Reports progress when it is due.
  bool stopped() const {
    if (interrupt_ == nullptr) return false;
    if (interrupt_->stop.load(std::memory_order_relaxed)) return true;
    if (std::this_thread::get_id() != caller_ || !(interrupt_->poll || reports())) return false;
    const auto now = std::chrono::steady_clock::now();
    if (now < next_poll_) return false;
    next_poll_ = now + std::chrono::milliseconds(20);
    if (reports()) report(share_done());
    if (!interrupt_->poll || !interrupt_->poll()) return false;
    interrupt_->stop.store(true, std::memory_order_relaxed);
    return true;
  }

  /// Throws Error(ErrorCode::interrupted) when stopped().
  void check() const {
    if (stopped()) throw Error(ErrorCode::interrupted, std::string(where_) + ": interrupted");
  }

  /// Credits finished work (any thread). Top-down builders credit, at a node big enough to be
  /// checked, its children too small to be (credit_small_children): each primitive once.
  void done(double work) const {
    if (reports()) done_.fetch_add(work, std::memory_order_relaxed);
  }
  void credit_small_children(std::size_t n, std::size_t left, std::size_t right) const {
    if (n < interrupt_node_size) return;  // its parent credited it already, or it is the root
    if (left < interrupt_node_size) done(double(left));
    if (right < interrupt_node_size) done(double(right));
  }

  /// The stage ended: reports 1 (on the calling thread).
  void finish() const {
    if (reports() && std::this_thread::get_id() == caller_) report(1.0);
  }

 private:
  bool reports() const { return interrupt_ != nullptr && stage_ != nullptr && interrupt_->progress; }
  // In [0, 1), or -1 when the stage does not know its amount of work.
  double share_done() const {
    if (!(work_ > 0)) return -1.0;
    // Spatial splits credit references, which can outnumber the triangles.
    return std::min(done_.load(std::memory_order_relaxed) / work_, 0.999);
  }
  void report(double share) const { interrupt_->progress(stage_, share); }

  Interrupt* interrupt_;
  const char* where_;
  const char* stage_;
  double work_;
  std::thread::id caller_;
  mutable std::atomic<double> done_{0.0};
  // Read and written by the calling thread only.
  mutable std::chrono::steady_clock::time_point next_poll_{};
};

}  // namespace hitscan
