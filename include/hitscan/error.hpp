// The one exception type hitscan throws on bad input or missing features. Every message says
// where (the function), what (the argument and index), which value, and what was expected.
#pragma once

#include <stdexcept>
#include <string>

namespace hitscan {

enum class ErrorCode {
  invalid_shape,       // an array or batch has the wrong size
  non_finite,          // NaN or infinity where a finite number is required
  index_out_of_range,  // a face index outside [0, vertex count)
  empty_mesh,          // no vertices or no faces
  invalid_ray,         // zero-length direction, negative or NaN tmin/tmax
  unknown_structure,   // a structure name that is not in the registry
  invalid_option,      // an option value outside its documented range
  unsupported,         // a feature that this build or machine lacks
  io_error,            // an unreadable or non-mesh file
  interrupted,         // stopped through an Interrupt (options.hpp) before it finished
  out_of_memory,       // a build needs more memory than is available
};

/// Derives from std::invalid_argument so that bindings map it to ValueError.
class Error : public std::invalid_argument {
 public:
  Error(ErrorCode code, const std::string& message) : std::invalid_argument(message), code_(code) {}
  ErrorCode code() const noexcept { return code_; }

 private:
  ErrorCode code_;
};

}  // namespace hitscan
