// What every batch query does around its kernel, shared by Accel and Instances: check every
// ray first, spread work items over the pool, and turn point pairs into segment rays.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "hitscan/options.hpp"
#include "hitscan/types.hpp"
#include "parallel/interrupt.hpp"
#include "parallel/thread_pool.hpp"

namespace hitscan {

/// Every ray checked (validate_rays) before any answer is written, in chunks of rays: over the
/// pool for large batches (the check reads as many bytes as the queries, and at 2 threads a
/// serial check took a fifth of the time of camera rays). The error reported is the first
/// one of the lowest chunk with an error, whatever the thread count.
void validate_batch(const RayBatchView& rays, const char* where, unsigned threads);

/// Work items [begin, end) of `grain` over the pool. With an Interrupt, every item checks it
/// first (a thread's range is cut into items even on one thread), and the call throws once
/// stopped.
template <typename Work>
void parallel_chunks(std::size_t count, std::size_t grain, const QueryOptions& options,
                     const char* where, Work work) {
  if (options.interrupt == nullptr) {
    ThreadPool::global().parallel_for(count, grain, options.threads, work);
    return;
  }
  const InterruptCheck interrupt(options.interrupt, where);
  ThreadPool::global().parallel_for(count, grain, options.threads,
                                    [&](std::size_t begin, std::size_t end) {
    for (std::size_t b = begin; b < end && !interrupt.stopped(); b += grain)
      work(b, std::min(end, b + grain));
  });
  interrupt.check();
}

/// The rays of visible(): segment p[i]..q[i] as the ray p + t (q - p), t in (tmin, tmax).
/// Each end is trimmed by eps times the magnitude of the coordinates there (the largest of
/// the point's and of the scene box's, lo..hi): a point computed on a surface is off it by a
/// few float spacings of those coordinates, whatever the segment's length. Coincident pairs,
/// and segments shorter than both trims, get an empty interval, which nothing can occlude.
/// Throws hitscan::Error (naming `where`) for non-finite points or pairs too far apart for
/// float.
class SegmentRays {
 public:
  SegmentRays(const float* p, const float* q, std::size_t count, float eps, Vec3f lo, Vec3f hi,
              const char* where);
  RayBatchView rays(const float* p) const {
    return {p, directions_.data(), tmin_.data(), 1, tmax_.data(), 1, tmin_.size()};
  }

 private:
  std::vector<float> directions_, tmin_, tmax_;
};

}  // namespace hitscan
