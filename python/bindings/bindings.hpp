// Shared declarations of the binding files: each bind_* function adds one topic to the module.
#pragma once

#include <nanobind/nanobind.h>

namespace hitscan_py {
void bind_errors(nanobind::module_& m);
void bind_mesh(nanobind::module_& m);
void bind_accel(nanobind::module_& m);
}  // namespace hitscan_py
