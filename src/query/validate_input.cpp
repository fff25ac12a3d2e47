#include "query/validate_input.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>

#include "query/structure.hpp"
#include "simd/cpu.hpp"

namespace hitscan {

std::string format_number(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", x);
  return buf;
}

std::string format_point(const float* p) {
  return "(" + format_number(p[0]) + ", " + format_number(p[1]) + ", " + format_number(p[2]) + ")";
}

namespace {

[[noreturn]] void fail(ErrorCode code, const char* where, const std::string& what) {
  throw Error(code, std::string(where) + ": " + what);
}

// The checks of every query's rays run before any answer is written, in one thread, so they
// are written as branch-free scans over blocks (which the compiler vectorizes) that only look
// for the first bad element, to name it, once a block has one. The slow, exact loops below
// each fast scan give the message.
constexpr std::size_t check_block = 4096;

/// True when any of the floats [0, n) is inf or NaN (exponent bits all set).
bool any_non_finite(const float* x, std::size_t n) {
  std::uint32_t bad = 0;
  for (std::size_t i = 0; i < n; ++i) {
    std::uint32_t bits;
    std::memcpy(&bits, x + i, sizeof bits);
    bad |= std::uint32_t((bits & 0x7f800000u) == 0x7f800000u);
  }
  return bad != 0;
}

void check_rows_finite(const float* rows, std::size_t first, std::size_t count, const char* where,
                       const char* name) {
  for (std::size_t begin = first; begin < count; begin += check_block) {
    const std::size_t end = std::min(count, begin + check_block);
    if (!any_non_finite(rows + 3 * begin, 3 * (end - begin))) continue;
    for (std::size_t i = begin; i < end; ++i) {
      const float* p = rows + 3 * i;
      if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2]))
        fail(ErrorCode::non_finite, where,
             std::string(name) + "[" + std::to_string(i) + "] = " + format_point(p) +
                 "; expected finite coordinates");
    }
  }
}

void check_direction_lengths(const float* rows, std::size_t first, std::size_t count,
                             const char* where, const char* name) {
  for (std::size_t begin = first; begin < count; begin += check_block) {
    const std::size_t end = std::min(count, begin + check_block);
    std::uint32_t bad = 0;
    for (std::size_t i = begin; i < end; ++i) {
      const float* d = rows + 3 * i;
      bad |= std::uint32_t(largest_component(d) < min_direction_component);
    }
    if (!bad) continue;
    for (std::size_t i = begin; i < end; ++i) {
      const float* d = rows + 3 * i;
      if (d[0] == 0.0f && d[1] == 0.0f && d[2] == 0.0f)
        fail(ErrorCode::invalid_ray, where,
             std::string(name) + "[" + std::to_string(i) +
                 "] = (0, 0, 0); expected a nonzero direction");
      if (largest_component(d) < min_direction_component)
        fail(ErrorCode::invalid_ray, where,
             std::string(name) + "[" + std::to_string(i) + "] = " + format_point(d) +
                 " is too short: expected a component of magnitude >= 2^-64 (5.4e-20), below "
                 "which t overflows float32 (t counts direction lengths; scale it up)");
    }
  }
}

void check_interval_bound(const float* values, std::size_t stride, std::size_t first,
                          std::size_t count, const char* where, const char* name) {
  const std::size_t n = stride == 0 ? 1 : count;  // a broadcast value: only the chunk at 0
  for (std::size_t begin = first; begin < n; begin += check_block) {
    const std::size_t end = std::min(n, begin + check_block);
    std::uint32_t bad = 0;
    if (stride == 1)
      for (std::size_t i = begin; i < end; ++i) bad |= std::uint32_t(!(values[i] >= 0.0f));
    else
      bad = 1;  // a broadcast value, or an unusual stride: the exact loop decides
    if (!bad) continue;
    for (std::size_t i = begin; i < end; ++i) {
      const float x = values[i * stride];
      if (std::isnan(x) || x < 0.0f)
        fail(ErrorCode::invalid_ray, where,
             std::string(name) + (stride == 0 ? "" : "[" + std::to_string(i) + "]") + " = " +
                 format_number(x) + "; expected a number >= 0 (inf allowed)");
    }
  }
}

}  // namespace

void validate_rays(const RayBatchView& rays, const char* where, std::size_t begin,
                   std::size_t end) {
  if (begin >= end) return;
  check_rows_finite(rays.origins, begin, end, where, "origins");
  check_rows_finite(rays.directions, begin, end, where, "directions");
  check_direction_lengths(rays.directions, begin, end, where, "directions");
  check_interval_bound(rays.tmin, rays.tmin_stride, begin, end, where, "tmin");
  check_interval_bound(rays.tmax, rays.tmax_stride, begin, end, where, "tmax");
}

void validate_rays(const RayBatchView& rays, const char* where) {
  validate_rays(rays, where, 0, rays.count);
}

void validate_build_options(const BuildOptions& options, const char* where) {
  bool known = false;
  std::string names;
  for (const auto& e : registry()) {
    known = known || e.name == options.structure;
    names += (names.empty() ? "" : ", ") + e.name;
  }
  if (!known)
    fail(ErrorCode::unknown_structure, where,
         "structure = '" + options.structure + "' is not registered; expected one of: " + names);
  for (const auto& e : registry())
    if (e.name == options.structure && e.unavailable)
      if (const std::string why = e.unavailable(); !why.empty())
        fail(ErrorCode::unsupported, where,
             "structure = '" + options.structure + "' is not available here: " + why);
  const auto check_source = [&](const char* option, const std::string& value,
                                 const std::vector<std::string>& sources) {
    if (std::find(sources.begin(), sources.end(), value) != sources.end()) return;
    std::string list;
    for (const std::string& n : sources) list += (list.empty() ? "" : ", ") + n;
    fail(ErrorCode::invalid_option, where,
         std::string(option) + " = '" + value + "'; expected one of: " + list);
  };
  check_source("collapse_from", options.collapse_from, collapse_sources());
  check_source("optimize_from", options.optimize_from, optimize_sources());
  Isa isa = Isa::scalar;
  if (options.kernel != "auto" && !parse_isa(options.kernel, isa))
    fail(ErrorCode::invalid_option, where,
         "kernel = '" + options.kernel + "'; expected one of: auto, scalar, sse4, avx2, avx512");
  if (options.kernel != "auto" && !cpu_supports(isa)) {
    std::string supported;
    for (Isa i : supported_isas()) supported += std::string(", ") + isa_name(i);
    fail(ErrorCode::invalid_option, where,
         "kernel = '" + options.kernel + "' is not supported by this CPU; expected one of: auto" +
             supported);
  }
  if (options.max_leaf_size < 1 || options.max_leaf_size > 65535)
    fail(ErrorCode::invalid_option, where,
         "max_leaf_size = " + std::to_string(options.max_leaf_size) +
             "; expected 1 <= max_leaf_size <= 65535");
  if (options.min_leaf_size < 1 || options.min_leaf_size > options.max_leaf_size)
    fail(ErrorCode::invalid_option, where,
         "min_leaf_size = " + std::to_string(options.min_leaf_size) +
             "; expected 1 <= min_leaf_size <= max_leaf_size (" +
             std::to_string(options.max_leaf_size) + ")");
  if (options.bin_count < 2 || options.bin_count > 4096)
    fail(ErrorCode::invalid_option, where,
         "bin_count = " + std::to_string(options.bin_count) + "; expected 2 <= bin_count <= 4096");
  if (!(options.spatial_alpha >= 0.0f && options.spatial_alpha <= 1.0f))
    fail(ErrorCode::invalid_option, where,
         "spatial_alpha = " + format_number(options.spatial_alpha) +
             "; expected 0 <= spatial_alpha <= 1");
  if (options.spatial_bins < 2 || options.spatial_bins > 4096)
    fail(ErrorCode::invalid_option, where,
         "spatial_bins = " + std::to_string(options.spatial_bins) +
             "; expected 2 <= spatial_bins <= 4096");
  if (!(options.reference_budget >= 1.0f && options.reference_budget <= 16.0f))
    fail(ErrorCode::invalid_option, where,
         "reference_budget = " + format_number(options.reference_budget) +
             "; expected 1 <= reference_budget <= 16");
  if (!(options.optimize_seconds >= 0.0) || !std::isfinite(options.optimize_seconds))
    fail(ErrorCode::invalid_option, where,
         "optimize_seconds = " + format_number(options.optimize_seconds) +
             "; expected a finite number >= 0 (0 = no limit)");
  if (!(options.traversal_cost >= 0.0f) || !std::isfinite(options.traversal_cost))
    fail(ErrorCode::invalid_option, where,
         "traversal_cost = " + format_number(options.traversal_cost) +
             "; expected a finite number >= 0");
  if (!(options.intersection_cost > 0.0f) || !std::isfinite(options.intersection_cost))
    fail(ErrorCode::invalid_option, where,
         "intersection_cost = " + format_number(options.intersection_cost) +
             "; expected a finite number > 0");
}

}  // namespace hitscan
