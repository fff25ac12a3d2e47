// PythonCall: how every long call of the bindings runs without the GIL.
//
// - Ctrl-C stops it: on the main thread its Interrupt polls Python's signal handlers (every
//   20 ms, between chunks of work), and the KeyboardInterrupt they raise is re-raised once the
//   call has stopped, with the GIL held again.
// - Interpreter exit stops every call in flight and waits for them to return: an atexit
//   handler sets their Interrupts and releases the GIL until none is left. A thread still in
//   C++ when the interpreter finalizes would be ended, when it next takes the GIL, through an
//   unwind that aborts the process ("terminate called without an active exception").
//   Calls made after that point raise at once.
#pragma once

#include <functional>
#include <memory>

#include <nanobind/nanobind.h>

#include "hitscan/options.hpp"

namespace hitscan_py {

class PythonCall {
 public:
  /// With the GIL held. `where` names the call in errors, e.g. "intersect()".
  explicit PythonCall(const char* where);
  ~PythonCall();
  PythonCall(const PythonCall&) = delete;
  PythonCall& operator=(const PythonCall&) = delete;

  /// For the options of the call (BuildOptions::interrupt, QueryOptions::interrupt).
  hitscan::Interrupt* interrupt() { return &interrupt_; }

  /// Lets `callback(stage, done)` hear a build's progress (Interrupt::progress), with the GIL,
  /// on the calling thread. None: nothing. What it raises stops the call and is re-raised.
  void report_progress(nanobind::object callback);

  /// Runs work without the GIL. An interrupted call raises KeyboardInterrupt (or whatever
  /// Python's signal handler raised) after Ctrl-C, or HitscanError when the interpreter exits.
  void run(const std::function<void()>& work);

 private:
  const char* where_;
  hitscan::Interrupt interrupt_;
  std::unique_ptr<nanobind::python_error> signal_error_;  // what the signal handler raised
  nanobind::object progress_;
};

/// Registers the atexit handler that stops and waits for the calls in flight (module init).
void stop_calls_at_exit();

}  // namespace hitscan_py
