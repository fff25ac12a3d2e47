#include "python_call.hpp"

#include <condition_variable>
#include <mutex>
#include <set>
#include <string>

#include "hitscan/error.hpp"

namespace nb = nanobind;

namespace hitscan_py {

namespace {

// The calls in flight, so that exit can stop them; touched with the GIL held or not.
struct InFlight {
  std::mutex mutex;
  std::condition_variable none_left;
  std::set<hitscan::Interrupt*> calls;
  bool exiting = false;
};

InFlight& in_flight() {
  static InFlight* const state = new InFlight;  // never destroyed: used until the very end
  return *state;
}

unsigned long main_thread_id = 0;  // Python's id of the main thread, set at module init

void stop_and_wait() {
  InFlight& f = in_flight();
  {
    std::lock_guard lock(f.mutex);
    f.exiting = true;
    for (hitscan::Interrupt* i : f.calls) i->stop.store(true);
  }
  // The calls need the GIL to return.
  nb::gil_scoped_release release;
  std::unique_lock lock(f.mutex);
  f.none_left.wait(lock, [&] { return f.calls.empty(); });
}

}  // namespace

PythonCall::PythonCall(const char* where) : where_(where) {
  InFlight& f = in_flight();
  {
    std::lock_guard lock(f.mutex);
    if (f.exiting)
      throw hitscan::Error(hitscan::ErrorCode::interrupted,
                           std::string(where) + ": the interpreter is exiting");
    f.calls.insert(&interrupt_);
  }
  // Only the main thread runs Python's signal handlers; elsewhere polling would only take
  // the GIL for nothing.
  if (PyThread_get_thread_ident() == main_thread_id) {
    interrupt_.poll = [this] {
      nb::gil_scoped_acquire gil;
      if (PyErr_CheckSignals() == 0) return false;
      signal_error_ = std::make_unique<nb::python_error>();  // takes the raised exception
      return true;
    };
  }
}

void PythonCall::report_progress(nb::object callback) {
  if (callback.is_none()) return;
  progress_ = std::move(callback);
  interrupt_.progress = [this](const char* stage, double done) {
    nb::gil_scoped_acquire gil;
    if (signal_error_) return;
    try {
      progress_(stage, done);
    } catch (nb::python_error& e) {
      signal_error_ = std::make_unique<nb::python_error>(std::move(e));
      interrupt_.stop.store(true);
    }
  };
}

PythonCall::~PythonCall() {
  InFlight& f = in_flight();
  std::lock_guard lock(f.mutex);
  f.calls.erase(&interrupt_);
  if (f.calls.empty()) f.none_left.notify_all();
}

void PythonCall::run(const std::function<void()>& work) {
  try {
    nb::gil_scoped_release release;
    work();
  } catch (const hitscan::Error& e) {
    if (e.code() != hitscan::ErrorCode::interrupted) throw;
    if (signal_error_) throw nb::python_error(*signal_error_);
    throw hitscan::Error(hitscan::ErrorCode::interrupted,
                         std::string(where_) + ": stopped, the interpreter is exiting");
  }
  // Raised after the last check (a Ctrl-C in the last chunk, a progress callback at a
  // stage's end): the work is done, but what Python raised is not dropped.
  if (signal_error_) throw nb::python_error(*signal_error_);
}

void stop_calls_at_exit() {
  main_thread_id = nb::cast<unsigned long>(
      nb::module_::import_("threading").attr("main_thread")().attr("ident"));
  nb::module_::import_("atexit").attr("register")(nb::cpp_function([] { stop_and_wait(); }));
}

}  // namespace hitscan_py
