// hitscan::Error -> hitscan.HitscanError, a subclass of ValueError.
#include <nanobind/nanobind.h>

#include "bindings.hpp"
#include "hitscan/error.hpp"

namespace nb = nanobind;

namespace hitscan_py {

void bind_errors(nb::module_& m) {
  nb::exception<hitscan::Error>(m, "HitscanError", PyExc_ValueError);
}

}  // namespace hitscan_py
