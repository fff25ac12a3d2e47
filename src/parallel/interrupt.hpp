// The check a long build or query makes between pieces of work against the caller's
// Interrupt (hitscan/options.hpp): its stop flag from any thread; its poll callback only on
// the thread that made the call (a Python signal check must run there) and at most every
// 20 ms, so that polling costs nothing measurable.
#pragma once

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
  /// `where` names the call in the error, e.g. "intersect()"; `interrupt` may be null.
  InterruptCheck(Interrupt* interrupt, const char* where)
      : interrupt_(interrupt), where_(where), caller_(std::this_thread::get_id()) {}

  /// True once the call must stop.
  bool stopped() const {
    if (interrupt_ == nullptr) return false;
    if (interrupt_->stop.load(std::memory_order_relaxed)) return true;
    if (!interrupt_->poll || std::this_thread::get_id() != caller_) return false;
    const auto now = std::chrono::steady_clock::now();
    if (now < next_poll_) return false;
    next_poll_ = now + std::chrono::milliseconds(20);
    if (!interrupt_->poll()) return false;
    interrupt_->stop.store(true, std::memory_order_relaxed);
    return true;
  }

  /// Throws Error(ErrorCode::interrupted) when stopped().
  void check() const {
    if (stopped()) throw Error(ErrorCode::interrupted, std::string(where_) + ": interrupted");
  }

 private:
  Interrupt* interrupt_;
  const char* where_;
  std::thread::id caller_;
  // Read and written by the calling thread only.
  mutable std::chrono::steady_clock::time_point next_poll_{};
};

}  // namespace hitscan
