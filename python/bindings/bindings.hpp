// Shared declarations of the binding files: each bind_* function adds one topic to the module.
#pragma once

#include <string>

#include <nanobind/nanobind.h>

#include "hitscan/accel.hpp"

namespace hitscan_py {
void bind_errors(nanobind::module_& m);
void bind_mesh(nanobind::module_& m);
void bind_accel(nanobind::module_& m);
void bind_instances(nanobind::module_& m);

/// "auto", "never" or "always" (Accel.update, Instances.set_transforms); else hitscan::Error.
hitscan::Rebuild rebuild_policy(const std::string& name, const char* where);
/// An UpdateReport as the dict Python sees (refit figures None without a refit).
nanobind::dict update_report(const hitscan::UpdateReport& r);
}  // namespace hitscan_py
