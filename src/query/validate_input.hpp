// Validation at the input edge. Each check throws hitscan::Error with a message naming the
// function, the argument, the index and the value, and what was expected.
#pragma once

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

/// Origins and directions finite, directions nonzero, tmin/tmax neither NaN nor negative.
void validate_rays(const RayBatchView& rays, const char* where);
/// The same for rays [begin, end) only (a broadcast tmin/tmax is checked with begin == 0).
void validate_rays(const RayBatchView& rays, const char* where, std::size_t begin,
                   std::size_t end);
/// Structure name known, option values in range.
void validate_build_options(const BuildOptions& options, const char* where);

}  // namespace hitscan
