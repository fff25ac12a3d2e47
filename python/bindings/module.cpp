// hitscan._core: calls the bind_* functions in order. The Python package wraps this module;
// user-facing shape and dtype checks live there (python/hitscan/api.py), value checks in C++.
#include "bindings.hpp"
#include "python_call.hpp"
#include "hitscan/version.hpp"

NB_MODULE(_core, m) {
  m.doc() = "hitscan native core (use the hitscan package, not this module)";
  m.attr("__version__") = HITSCAN_VERSION_STRING;
  hitscan_py::bind_errors(m);
  hitscan_py::bind_mesh(m);
  hitscan_py::bind_accel(m);
  hitscan_py::bind_instances(m);
  hitscan_py::stop_calls_at_exit();
}
