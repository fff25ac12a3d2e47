// Validation at the input edge. Each check throws hitscan::Error with a message naming the
// function, the argument, the index and the value, and what was expected.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <string>

#include "hitscan/error.hpp"
#include "hitscan/options.hpp"
#include "hitscan/types.hpp"

namespace hitscan {

/// "%g"-style text of a number, for messages.
std::string format_number(double x);
/// "(x, y, z)" text of a point, for messages.
std::string format_point(const float* p);

/// The smallest largest-component a direction may have. Below it t overflows float32 (t is
/// measured in direction lengths: 1 / 2^-130 is no float) or the box tests' reciprocals lose
/// hits that naive keeps (seen from 2^-126); 2^-64 leaves 60 binary orders of headroom.
inline constexpr float min_direction_component = 0x1p-64f;
inline float largest_component(const float* d) {
  return std::max(std::max(std::abs(d[0]), std::abs(d[1])), std::abs(d[2]));
}

/// Origins and directions finite, directions of a largest component of at least
/// min_direction_component, tmin/tmax neither NaN nor negative.
void validate_rays(const RayBatchView& rays, const char* where);
/// The same for rays [begin, end) only (a broadcast tmin/tmax is checked with begin == 0).
void validate_rays(const RayBatchView& rays, const char* where, std::size_t begin,
                   std::size_t end);
/// Structure name known, option values in range.
void validate_build_options(const BuildOptions& options, const char* where);

}  // namespace hitscan
