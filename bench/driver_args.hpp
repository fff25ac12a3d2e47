// What every bench driver shares (hitscan_bench_build, hitscan_bench_trace and the peers):
// reading the command line, reporting its errors, and timing (seconds, median of runs).
// Header-only and the standard library only, so that a peer driver links nothing of hitscan.
#pragma once

#include <algorithm>
#include <chrono>
#include <climits>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <utility>
#include <vector>

namespace driver {

// The driver's name in error messages and its usage line; each main() sets them first.
inline const char* program = "hitscan_driver";
inline const char* usage_line = nullptr;

[[noreturn]] inline void fail(const std::string& msg) {
  std::fprintf(stderr, "%s: error: %s\n", program, msg.c_str());
  if (usage_line) std::fprintf(stderr, "usage: %s %s\n", program, usage_line);
  std::exit(2);
}

template <class F>
double seconds(F&& f) {
  const auto start = std::chrono::steady_clock::now();
  f();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

inline double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// One warm-up run, then the median of repeat timed runs.
template <class F>
double median_seconds(int repeat, F&& run) {
  run();
  std::vector<double> times;
  for (int r = 0; r < repeat; ++r) times.push_back(seconds(run));
  return median(times);
}

inline std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::size_t b = 0;
  for (;;) {
    const std::size_t e = s.find(sep, b);
    out.push_back(s.substr(b, e == std::string::npos ? std::string::npos : e - b));
    if (e == std::string::npos) return out;
    b = e + 1;
  }
}

inline long to_int(const std::string& s, const std::string& what, long lo, long hi = 4096) {
  char* end = nullptr;
  const long x = std::strtol(s.c_str(), &end, 10);
  if (s.empty() || *end || x < lo || x > hi)
    fail(what + " = '" + s + "'; expected an integer in [" + std::to_string(lo) + ", " +
         std::to_string(hi) + "]");
  return x;
}

// Every name in a comma list must be one of allowed; returns the list.
inline std::vector<std::string> names_from(const std::string& list, const std::string& what,
                                           const std::vector<std::string>& allowed) {
  std::vector<std::string> out = split(list, ',');
  for (const auto& name : out)
    if (std::find(allowed.begin(), allowed.end(), name) == allowed.end()) {
      std::string expected;
      for (const auto& a : allowed) expected += (expected.empty() ? "" : ", ") + a;
      fail(what + ": unknown name '" + name + "'; expected " + expected);
    }
  return out;
}

// The command line, argument by argument:
//   for (Flags f(argc, argv); f.next();) if (f.is("--runs")) runs = f.integer(1); ...
class Flags {
 public:
  Flags(int argc, char** argv) : argc_(argc), argv_(argv) {}
  bool next() { return ++i_ < argc_; }
  const std::string& arg() const { return arg_ = argv_[i_]; }
  bool is(const char* flag) const { return arg() == flag; }
  /// The argument after the flag.
  std::string value() {
    const std::string flag = arg();
    if (i_ + 1 >= argc_) fail(flag + " needs a value");
    return argv_[++i_];
  }
  long integer(long lo, long hi = 4096) {
    const std::string flag = arg();
    return to_int(value(), flag, lo, hi);
  }
  /// A comma list of integers, at least one.
  std::vector<long> integers(long lo, long hi = 4096) {
    const std::string flag = arg();
    std::vector<long> out;
    for (const std::string& s : split(value(), ',')) out.push_back(to_int(s, flag, lo, hi));
    return out;
  }
  /// NAME=PATH.
  std::pair<std::string, std::string> name_and_path() {
    const std::string flag = arg(), v = value();
    const std::size_t eq = v.find('=');
    if (eq == std::string::npos || eq == 0) fail(flag + " " + v + "; expected NAME=PATH");
    return {v.substr(0, eq), v.substr(eq + 1)};
  }

 private:
  int argc_;
  char** argv_;
  int i_ = 0;
  mutable std::string arg_;
};

}  // namespace driver
