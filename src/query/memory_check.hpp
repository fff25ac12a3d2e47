// The memory a build may take, checked before it starts: a build that cannot fit raises
// Error(out_of_memory) naming what it needs and what is available, instead of being killed by
// the kernel half-way (Linux overcommits, so a failed allocation is rarely reported) or
// throwing std::bad_alloc from deep inside a builder.
#pragma once

#include <cstddef>
#include <optional>
#include <string>

namespace hitscan {

/// Bytes the process may still allocate: the least of the system's available memory
/// (MemAvailable), the cgroup's limit less its usage, and the address-space limit (RLIMIT_AS)
/// less the address space in use. None when nothing can be read.
std::optional<std::size_t> available_memory_bytes();

/// "3.1 GiB" (MiB below one GiB).
std::string format_bytes(double bytes);

/// Throws Error(out_of_memory) before a build of `structure` over `triangles` triangles whose
/// estimated peak (`bytes_per_triangle` each) exceeds the memory available.
void check_build_memory(const std::string& structure, std::size_t triangles,
                        std::size_t bytes_per_triangle);

/// The same error for a build that failed to allocate after all (std::bad_alloc).
[[noreturn]] void throw_out_of_memory(const std::string& structure, std::size_t triangles,
                                      std::size_t bytes_per_triangle);

}  // namespace hitscan
