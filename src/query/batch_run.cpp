#include "query/batch_run.hpp"

#include <algorithm>
#include <cmath>
#include <exception>
#include <mutex>
#include <string>

#include "hitscan/error.hpp"
#include "query/validate_input.hpp"

namespace hitscan {

void validate_batch(const RayBatchView& rays, const char* where, unsigned threads) {
  constexpr std::size_t grain = std::size_t(1) << 15;
  if (rays.count <= grain || threads == 1) {
    for (std::size_t b = 0; b < rays.count; b += grain)
      validate_rays(rays, where, b, std::min(rays.count, b + grain));
    return;
  }
  std::mutex mutex;
  std::size_t failed_at = rays.count;
  std::exception_ptr error;
  ThreadPool::global().parallel_for(rays.count, grain, threads, [&](std::size_t b, std::size_t e) {
    try {
      validate_rays(rays, where, b, e);
    } catch (const Error&) {
      const std::lock_guard<std::mutex> lock(mutex);
      if (b < failed_at) failed_at = b, error = std::current_exception();
    }
  });
  if (error) std::rethrow_exception(error);
}

SegmentRays::SegmentRays(const float* p, const float* q, std::size_t count, float eps, Vec3f lo,
                         Vec3f hi, const char* where)
    : directions_(3 * count), tmin_(count), tmax_(count) {
  if (!(eps >= 0.0f && eps < 1.0f))
    throw Error(ErrorCode::invalid_option,
                std::string(where) + ": eps = " + format_number(eps) + "; expected 0 <= eps < 1");
  const float scene = std::max({std::abs(lo.x), std::abs(lo.y), std::abs(lo.z), std::abs(hi.x),
                                std::abs(hi.y), std::abs(hi.z)});
  const double scene_magnitude = std::isfinite(scene) ? scene : 0.0;
  const auto magnitude = [&](const float* x) {
    return std::max({double(std::abs(x[0])), double(std::abs(x[1])), double(std::abs(x[2])),
                     scene_magnitude});
  };
  for (std::size_t i = 0; i < count; ++i) {
    for (int k = 0; k < 3; ++k) {
      if (!std::isfinite(p[3 * i + k]) || !std::isfinite(q[3 * i + k]))
        throw Error(ErrorCode::non_finite,
                    std::string(where) + ": " + (std::isfinite(p[3 * i + k]) ? "q[" : "p[") +
                        std::to_string(i) + "] = " +
                        format_point((std::isfinite(p[3 * i + k]) ? q : p) + 3 * i) +
                        "; expected finite coordinates");
      directions_[3 * i + k] = q[3 * i + k] - p[3 * i + k];
    }
    const float* d = directions_.data() + 3 * i;
    // Finite points can still be too far apart for float (e.g. -3e38 and 3e38).
    if (!std::isfinite(d[0]) || !std::isfinite(d[1]) || !std::isfinite(d[2]))
      throw Error(ErrorCode::non_finite,
                  std::string(where) + ": q[" + std::to_string(i) + "] - p[" +
                      std::to_string(i) + "] = " + format_point(d) +
                      " overflows float32; expected points less than 3.4e38 apart per axis");
    // Coincident, or closer than the shortest direction a query takes: nothing lies between.
    if (largest_component(d) < min_direction_component) {
      directions_[3 * i] = 1.0f;
      tmin_[i] = 0.0f, tmax_[i] = 0.0f;
      continue;
    }
    const double length = std::sqrt(double(d[0]) * d[0] + double(d[1]) * d[1] + double(d[2]) * d[2]);
    const double t0 = eps * magnitude(p + 3 * i) / length;
    const double t1 = 1.0 - eps * magnitude(q + 3 * i) / length;
    tmin_[i] = t0 < t1 ? float(t0) : 0.0f;
    tmax_[i] = t0 < t1 ? float(t1) : 0.0f;
  }
}

}  // namespace hitscan
