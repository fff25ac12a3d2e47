#include "simd/cpu.hpp"

namespace hitscan {

namespace {
constexpr Isa all_isas[] = {Isa::scalar, Isa::sse4, Isa::avx2, Isa::avx512};
}

const char* isa_name(Isa isa) {
  switch (isa) {
    case Isa::scalar: return "scalar";
    case Isa::sse4: return "sse4";
    case Isa::avx2: return "avx2";
    case Isa::avx512: return "avx512";
  }
  return "?";
}

bool parse_isa(const std::string& name, Isa& isa) {
  for (Isa i : all_isas)
    if (name == isa_name(i)) return isa = i, true;
  return false;
}

bool cpu_supports(Isa isa) {
#if defined(__x86_64__) || defined(__i386__)
  // libgcc's checks include the OS's XSAVE support for the AVX and AVX-512 register state.
  __builtin_cpu_init();
  switch (isa) {
    case Isa::scalar: return true;
    case Isa::sse4: return __builtin_cpu_supports("sse4.2") && __builtin_cpu_supports("popcnt");
    case Isa::avx2:
      return cpu_supports(Isa::sse4) && __builtin_cpu_supports("avx2") &&
             __builtin_cpu_supports("bmi") && __builtin_cpu_supports("bmi2");
    case Isa::avx512:
      return cpu_supports(Isa::avx2) && __builtin_cpu_supports("avx512f") &&
             __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512bw") &&
             __builtin_cpu_supports("avx512dq");
  }
  return false;
#else
  return isa == Isa::scalar;
#endif
}

Isa best_isa() {
  static const Isa best = [] {
    Isa b = Isa::scalar;
    for (Isa i : all_isas)
      if (cpu_supports(i)) b = i;
    return b;
  }();
  return best;
}

std::vector<Isa> supported_isas() {
  std::vector<Isa> out;
  for (Isa i : all_isas)
    if (cpu_supports(i)) out.push_back(i);
  return out;
}

}  // namespace hitscan
