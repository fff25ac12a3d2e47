// device_bvh2.hpp for builds without CUDA (HITSCAN_CUDA=OFF, or no nvcc found): cuda.*
// structures are listed as unavailable with this reason, and nothing here is ever reached
// through the registry; direct calls throw the same reason.
#include <stdexcept>

#include "cuda/device_bvh2.hpp"

namespace hitscan::cuda {

namespace {
[[noreturn]] void absent() { throw std::runtime_error("cuda.bvh2: " + unavailable_reason()); }
}  // namespace

const std::string& unavailable_reason() {
  static const std::string reason = "hitscan was built without CUDA";
  return reason;
}

DeviceBuffer::DeviceBuffer(std::size_t) { absent(); }
DeviceBuffer::DeviceBuffer(DeviceBuffer&&) noexcept {}
DeviceBuffer& DeviceBuffer::operator=(DeviceBuffer&&) noexcept { return *this; }
DeviceBuffer::~DeviceBuffer() = default;
void DeviceBuffer::upload(const void*, std::size_t, std::size_t) { absent(); }
void DeviceBuffer::download(void*, std::size_t, std::size_t) const { absent(); }

struct DeviceBvh2::Impl {};
DeviceBvh2::DeviceBvh2(const GpuBvh2&) { absent(); }
DeviceBvh2::~DeviceBvh2() = default;
void DeviceBvh2::intersect(const RayBatchView&, const HitBatchView&, const TraceConfig&) const { absent(); }
void DeviceBvh2::occluded(const RayBatchView&, std::uint8_t*, const TraceConfig&) const { absent(); }
void DeviceBvh2::intersect_device(const RayBatchView&, const HitBatchView&, const TraceConfig&) const {
  absent();
}
void DeviceBvh2::occluded_device(const RayBatchView&, std::uint8_t*, const TraceConfig&) const {
  absent();
}
std::size_t DeviceBvh2::device_bytes() const { return 0; }
std::string DeviceBvh2::device_name() const { return ""; }

}  // namespace hitscan::cuda
