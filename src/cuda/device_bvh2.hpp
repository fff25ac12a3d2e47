// The flattened BVH2 on a CUDA device: uploaded once, traced by the kernels of
// device_bvh2.cu, which run traversal/gpu_bvh2.hpp. This header is plain C++ (no CUDA
// headers), so the rest of the library and the benchmarks include it from the host compiler;
// without CUDA, device_none.cpp implements it by reporting why no device can be used.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "hitscan/types.hpp"
#include "layouts/gpu_bvh2.hpp"

namespace hitscan::cuda {

/// "" when a CUDA device can be used, else why not: "hitscan was built without CUDA", or
/// "no CUDA device: cudaGetDeviceCount returned ..." (no driver, no GPU). Asked once.
const std::string& unavailable_reason();

/// How the kernels run. Every setting gives the same hits up to ties; they differ in speed.
struct TraceConfig {
  /// Speculative while-while traversal (Aila and Laine 2009); false: plain while-while.
  bool speculative = true;
  /// Sort the rays by ray_sort_key on the device (CUB radix sort) before tracing, results
  /// scattered back to the callers' order: coherence for incoherent secondary rays, for the
  /// cost of a key kernel and a sort.
  bool sort_rays = false;
  /// Persistent threads: as many warps as fit on the device at once, each fetching 32 rays at
  /// a time from a global counter, instead of one thread per ray.
  bool persistent = false;
};

/// Device memory for benchmarks and tests that keep rays on the device.
class DeviceBuffer {
 public:
  DeviceBuffer() = default;
  explicit DeviceBuffer(std::size_t bytes);
  DeviceBuffer(DeviceBuffer&& other) noexcept;
  DeviceBuffer& operator=(DeviceBuffer&& other) noexcept;
  ~DeviceBuffer();
  void upload(const void* host, std::size_t bytes, std::size_t offset = 0);
  void download(void* host, std::size_t bytes, std::size_t offset = 0) const;
  void* data() const { return data_; }
  std::size_t size() const { return bytes_; }

 private:
  void* data_ = nullptr;
  std::size_t bytes_ = 0;
};

class DeviceBvh2 {
 public:
  /// Uploads the layout; throws std::runtime_error naming the failing CUDA call.
  explicit DeviceBvh2(const GpuBvh2& bvh);
  ~DeviceBvh2();
  DeviceBvh2(const DeviceBvh2&) = delete;
  DeviceBvh2& operator=(const DeviceBvh2&) = delete;

  /// Host arrays in and out (copied to and from the device). Rays already validated.
  void intersect(const RayBatchView& rays, const HitBatchView& hits, const TraceConfig& config) const;
  void occluded(const RayBatchView& rays, std::uint8_t* out, const TraceConfig& config) const;
  /// Device arrays in and out, no copies (every pointer of the views on the device; hits.u
  /// and hits.v may be null). Returns when the results are written.
  void intersect_device(const RayBatchView& rays, const HitBatchView& hits,
                        const TraceConfig& config) const;
  void occluded_device(const RayBatchView& rays, std::uint8_t* out, const TraceConfig& config) const;

  /// Bytes of the nodes and triangles on the device.
  std::size_t device_bytes() const;
  /// "NVIDIA H100 80GB HBM3 (sm_90, 132 SMs)".
  std::string device_name() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace hitscan::cuda
