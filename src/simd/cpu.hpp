// Instruction sets the kernels are compiled for, and which of them this CPU runs. Kernels are
// chosen at run time from what the CPU reports (never by -march=native), so one binary runs
// everywhere and uses the widest vectors each machine has.
#pragma once

#include <string>
#include <vector>

namespace hitscan {

enum class Isa : int { scalar, sse4, avx2, avx512 };

/// "scalar", "sse4", "avx2", "avx512".
const char* isa_name(Isa isa);
/// Parses an isa_name; false when name is none of them.
bool parse_isa(const std::string& name, Isa& isa);
/// True when this CPU (and OS) can run the kernels compiled for isa.
bool cpu_supports(Isa isa);
/// The widest supported isa.
Isa best_isa();
/// Every supported isa, narrowest first.
std::vector<Isa> supported_isas();

}  // namespace hitscan
