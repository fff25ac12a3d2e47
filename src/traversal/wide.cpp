#include "traversal/wide.hpp"

namespace hitscan {

#define HITSCAN_DECLARE_WIDE(isa)            \
  namespace wide_##isa {                     \
  const WideKernels<4>& kernels4();          \
  const WideKernels<8>& kernels8();          \
  }
HITSCAN_DECLARE_WIDE(scalar)
HITSCAN_DECLARE_WIDE(sse4)
HITSCAN_DECLARE_WIDE(avx2)
HITSCAN_DECLARE_WIDE(avx512)
#undef HITSCAN_DECLARE_WIDE

template <>
const WideKernels<4>& wide_kernels<4>(Isa isa) {
  switch (isa) {
    case Isa::sse4: return wide_sse4::kernels4();
    case Isa::avx2: return wide_avx2::kernels4();
    case Isa::avx512: return wide_avx512::kernels4();
    default: return wide_scalar::kernels4();
  }
}

template <>
const WideKernels<8>& wide_kernels<8>(Isa isa) {
  switch (isa) {
    case Isa::sse4: return wide_sse4::kernels8();
    case Isa::avx2: return wide_avx2::kernels8();
    case Isa::avx512: return wide_avx512::kernels8();
    default: return wide_scalar::kernels8();
  }
}

}  // namespace hitscan
