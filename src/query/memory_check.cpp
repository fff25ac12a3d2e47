#include "query/memory_check.hpp"

#include <sys/resource.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "hitscan/error.hpp"

namespace hitscan {
namespace {

/// The value of a "Key:   123 kB" line of a /proc file, in bytes.
std::optional<std::size_t> proc_kib(const char* path, const std::string& key) {
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind(key, 0) != 0) continue;
    std::istringstream fields(line.substr(key.size()));
    std::size_t kib = 0;
    if (fields >> kib) return kib * 1024;
  }
  return std::nullopt;
}

std::optional<std::size_t> read_number(const char* path) {
  std::ifstream in(path);
  std::size_t value = 0;
  if (in >> value) return value;  // "max" (no limit) does not parse
  return std::nullopt;
}

std::string with_commas(std::size_t n) {
  std::string digits = std::to_string(n), out;
  for (std::size_t i = 0; i < digits.size(); ++i) {
    if (i > 0 && (digits.size() - i) % 3 == 0) out += ',';
    out += digits[i];
  }
  return out;
}

std::string needs(const std::string& structure, std::size_t triangles,
                  std::size_t bytes_per_triangle) {
  return "build(): " + structure + " over " + with_commas(triangles) + " triangles needs about " +
         format_bytes(double(triangles) * double(bytes_per_triangle));
}

}  // namespace

std::optional<std::size_t> available_memory_bytes() {
  std::optional<std::size_t> best = proc_kib("/proc/meminfo", "MemAvailable:");
  const auto take = [&](std::size_t bytes) { best = best ? std::min(*best, bytes) : bytes; };
  const auto limit = read_number("/sys/fs/cgroup/memory.max");
  const auto usage = read_number("/sys/fs/cgroup/memory.current");
  if (limit && usage) take(*limit > *usage ? *limit - *usage : 0);
  rlimit as{};
  if (getrlimit(RLIMIT_AS, &as) == 0 && as.rlim_cur != RLIM_INFINITY) {
    const std::size_t in_use = proc_kib("/proc/self/status", "VmSize:").value_or(0);
    take(as.rlim_cur > in_use ? std::size_t(as.rlim_cur) - in_use : 0);
  }
  return best;
}

std::string format_bytes(double bytes) {
  char text[32];
  if (bytes >= 0x1p30) std::snprintf(text, sizeof text, "%.1f GiB", bytes / 0x1p30);
  else std::snprintf(text, sizeof text, "%.0f MiB", bytes / 0x1p20);
  return text;
}

void check_build_memory(const std::string& structure, std::size_t triangles,
                        std::size_t bytes_per_triangle) {
  const std::optional<std::size_t> available = available_memory_bytes();
  if (!available || double(triangles) * double(bytes_per_triangle) <= double(*available)) return;
  throw Error(ErrorCode::out_of_memory, needs(structure, triangles, bytes_per_triangle) + "; " +
                                            format_bytes(double(*available)) +
                                            " are available");
}

void throw_out_of_memory(const std::string& structure, std::size_t triangles,
                         std::size_t bytes_per_triangle) {
  throw Error(ErrorCode::out_of_memory, needs(structure, triangles, bytes_per_triangle) +
                                            " and ran out of memory");
}

}  // namespace hitscan
