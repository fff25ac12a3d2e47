// CUDA kernels over the flattened BVH2: one thread per ray (or persistent warps fetching rays
// from a counter, Aila and Laine 2009), each running the shared traversal of
// traversal/gpu_bvh2.hpp with the warp vote of the device; optionally the rays are first
// sorted by their Morton key (CUB radix sort) and the results scattered back. Compiled with
// --fmad=false, so the triangle test gives bitwise the t, u, v of the CPU kernels (which are
// compiled with -ffp-contract=off).
#include "cuda/device_bvh2.hpp"

#include <cuda_runtime.h>

#include <cub/device/device_radix_sort.cuh>

#include <algorithm>
#include <cstring>
#include <limits>
#include <mutex>
#include <stdexcept>
#include <string>
#include <vector>

#include "traversal/gpu_bvh2.hpp"

namespace hitscan::cuda {

namespace {

void check(cudaError_t e, const char* what) {
  if (e != cudaSuccess)
    throw std::runtime_error(std::string("cuda.bvh2: ") + what + " failed: " +
                             cudaGetErrorName(e) + " (" + cudaGetErrorString(e) + ")");
}

std::string probe_device() {
  int count = 0;
  const cudaError_t e = cudaGetDeviceCount(&count);
  if (e != cudaSuccess) {
    (void)cudaGetLastError();  // clear the sticky error, so later calls report their own
    return std::string("no CUDA device: cudaGetDeviceCount returned ") + cudaGetErrorName(e) +
           " (" + cudaGetErrorString(e) + ")";
  }
  if (count == 0) return "no CUDA device: cudaGetDeviceCount found 0 devices";
  return "";
}

/// Node and triangle reads through the read-only data cache, 16 bytes at a time.
struct DeviceMemory {
  const GpuBvh2Node* nodes;
  const GpuTriangle* tris;
  __device__ __forceinline__ GpuBvh2Node node(std::int32_t i) const {
    const float4* p = reinterpret_cast<const float4*>(nodes + i);
    const float4 v[4] = {__ldg(p), __ldg(p + 1), __ldg(p + 2), __ldg(p + 3)};
    GpuBvh2Node n;
    std::memcpy(&n, v, sizeof n);
    return n;
  }
  __device__ __forceinline__ GpuTriangle triangle(std::int32_t i) const {
    const float4* p = reinterpret_cast<const float4*>(tris + i);
    const float4 v[3] = {__ldg(p), __ldg(p + 1), __ldg(p + 2)};
    GpuTriangle t;
    std::memcpy(&t, v, sizeof t);
    return t;
  }
};

struct WarpVote {
  __device__ __forceinline__ bool any(bool p) const { return __any_sync(__activemask(), p); }
};

struct KernelArgs {
  DeviceMemory mem;
  RayBatchView rays;             // device pointers
  HitBatchView hits;             // ClosestHit
  std::uint8_t* out;             // AnyHit
  const std::uint32_t* order;    // sorted ray order, or null
  Aabb bounds;                   // the root's box, for the box tests' slack
  std::uint32_t count;
  std::uint32_t* next;           // persistent threads: the next unclaimed ray
};

template <typename Policy, bool Speculative>
__device__ __forceinline__ void trace_ray(const KernelArgs& a, std::uint32_t i) {
  const std::uint32_t j = a.order ? a.order[i] : i;
  RayQuery q;
  const float* o = a.rays.origins + 3 * std::size_t(j);
  const float* d = a.rays.directions + 3 * std::size_t(j);
  q.org = {o[0], o[1], o[2]};
  q.dir = {d[0], d[1], d[2]};
  q.tmin = a.rays.tmin[j * a.rays.tmin_stride];
  if (a.rays.include_tmin) q.tmin = nextafterf(q.tmin, -INFINITY);
  q.tmax = a.rays.tmax[j * a.rays.tmax_stride];
  q.slack = box_slack(q.org, q.dir, a.bounds);
  const BoxRay br = BoxRay::make(q.org, q.dir);
  const WatertightRay wr = WatertightRay::make(q.org, q.dir);
  NoCounters counters;
  trace_gpu_bvh2<Policy, Speculative, gpu_runtime_axis>(a.mem, br, permute_axes(wr), wr.kz, q,
                                                        WarpVote{}, counters);
  const bool found = q.prim != std::numeric_limits<std::uint32_t>::max();
  if constexpr (Policy::stop_at_first_hit) {
    a.out[j] = found ? 1 : 0;
  } else {
    a.hits.t[j] = found ? q.hit.t : __int_as_float(0x7f800000);  // +inf
    a.hits.prim[j] = found ? static_cast<std::int32_t>(q.prim) : invalid_prim;
    if (a.hits.u) a.hits.u[j] = found ? q.hit.u : 0.0f;
    if (a.hits.v) a.hits.v[j] = found ? q.hit.v : 0.0f;
  }
}

constexpr int block_size = 128;

template <typename Policy, bool Speculative>
__global__ void __launch_bounds__(block_size) trace_kernel(KernelArgs a) {
  const std::uint32_t i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i < a.count) trace_ray<Policy, Speculative>(a, i);
}

// Persistent threads: each warp claims 32 consecutive rays at a time until none are left.
template <typename Policy, bool Speculative>
__global__ void __launch_bounds__(block_size) trace_persistent_kernel(KernelArgs a) {
  const unsigned lane = threadIdx.x & 31u;
  for (;;) {
    std::uint32_t base = 0;
    if (lane == 0) base = atomicAdd(a.next, 32u);
    base = __shfl_sync(0xffffffffu, base, 0);
    if (base >= a.count) return;
    if (base + lane < a.count) trace_ray<Policy, Speculative>(a, base + lane);
  }
}

__global__ void key_kernel(RayBatchView rays, Aabb box, std::uint32_t count,
                           std::uint64_t* keys, std::uint32_t* index) {
  const std::uint32_t i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i >= count) return;
  const float* o = rays.origins + 3 * std::size_t(i);
  const float* d = rays.directions + 3 * std::size_t(i);
  keys[i] = ray_sort_key({o[0], o[1], o[2]}, {d[0], d[1], d[2]}, box);
  index[i] = i;
}

unsigned blocks_for(std::size_t n) { return unsigned((n + block_size - 1) / block_size); }

}  // namespace

const std::string& unavailable_reason() {
  static const std::string reason = probe_device();
  return reason;
}

// ---- DeviceBuffer ---------------------------------------------------------------------------

DeviceBuffer::DeviceBuffer(std::size_t bytes) : bytes_(bytes) {
  if (bytes) check(cudaMalloc(&data_, bytes), "cudaMalloc");
}
DeviceBuffer::DeviceBuffer(DeviceBuffer&& other) noexcept : data_(other.data_), bytes_(other.bytes_) {
  other.data_ = nullptr;
  other.bytes_ = 0;
}
DeviceBuffer& DeviceBuffer::operator=(DeviceBuffer&& other) noexcept {
  if (this != &other) {
    if (data_) (void)cudaFree(data_);
    data_ = other.data_, bytes_ = other.bytes_;
    other.data_ = nullptr, other.bytes_ = 0;
  }
  return *this;
}
DeviceBuffer::~DeviceBuffer() {
  if (data_) (void)cudaFree(data_);
}
void DeviceBuffer::upload(const void* host, std::size_t bytes, std::size_t offset) {
  if (bytes) check(cudaMemcpy(static_cast<char*>(data_) + offset, host, bytes, cudaMemcpyHostToDevice), "cudaMemcpy to the device");
}
void DeviceBuffer::download(void* host, std::size_t bytes, std::size_t offset) const {
  if (bytes) check(cudaMemcpy(host, static_cast<const char*>(data_) + offset, bytes, cudaMemcpyDeviceToHost), "cudaMemcpy from the device");
}

// ---- DeviceBvh2 -----------------------------------------------------------------------------

namespace {

/// A buffer that only grows: scratch reused by every query.
void reserve(DeviceBuffer& b, std::size_t bytes) {
  if (b.size() < bytes) b = DeviceBuffer(bytes);
}

template <typename T>
T* as(const DeviceBuffer& b) {
  return static_cast<T*>(b.data());
}

}  // namespace

struct DeviceBvh2::Impl {
  DeviceBuffer nodes, tris;
  std::size_t node_count = 0;
  Aabb bounds;
  int device = 0;
  int sm_count = 0;
  std::string name;
  // Scratch, reused by every query; queries take turns.
  mutable std::mutex mutex;
  mutable DeviceBuffer keys_in, keys_out, index_in, index_out, sort_temp, counter;
  mutable DeviceBuffer ray_copy, result_copy;

  template <typename Policy>
  void run(const RayBatchView& rays, const HitBatchView& hits, std::uint8_t* out,
           const TraceConfig& config) const;
};

template <typename Policy>
void DeviceBvh2::Impl::run(const RayBatchView& rays, const HitBatchView& hits, std::uint8_t* out,
                           const TraceConfig& config) const {
  if (rays.count == 0) return;
  if (rays.count > std::numeric_limits<std::uint32_t>::max() - 64)
    throw std::runtime_error("cuda.bvh2: at most 2^32 - 65 rays per call");
  const auto n = static_cast<std::uint32_t>(rays.count);
  check(cudaSetDevice(device), "cudaSetDevice");
  if (node_count == 0) {  // empty tree: every ray misses
    if constexpr (Policy::stop_at_first_hit) {
      check(cudaMemset(out, 0, n), "cudaMemset");
    } else {
      // t = +inf (0x7f800000 per float cannot be set by a byte memset): write on the host side.
      std::vector<float> inf(n, std::numeric_limits<float>::infinity());
      check(cudaMemcpy(hits.t, inf.data(), n * sizeof(float), cudaMemcpyHostToDevice), "cudaMemcpy");
      check(cudaMemset(hits.prim, 0xff, n * sizeof(std::int32_t)), "cudaMemset");
      if (hits.u) check(cudaMemset(hits.u, 0, n * sizeof(float)), "cudaMemset");
      if (hits.v) check(cudaMemset(hits.v, 0, n * sizeof(float)), "cudaMemset");
    }
    check(cudaDeviceSynchronize(), "cudaDeviceSynchronize");
    return;
  }
  KernelArgs a{};
  a.mem = {as<const GpuBvh2Node>(nodes), as<const GpuTriangle>(tris)};
  a.rays = rays;
  a.hits = hits;
  a.out = out;
  a.count = n;
  a.bounds = bounds;
  if (config.sort_rays) {
    reserve(keys_in, n * sizeof(std::uint64_t));
    reserve(keys_out, n * sizeof(std::uint64_t));
    reserve(index_in, n * sizeof(std::uint32_t));
    reserve(index_out, n * sizeof(std::uint32_t));
    key_kernel<<<blocks_for(n), block_size>>>(rays, bounds, n, as<std::uint64_t>(keys_in),
                                              as<std::uint32_t>(index_in));
    check(cudaGetLastError(), "key kernel launch");
    std::size_t temp_bytes = 0;
    check(cub::DeviceRadixSort::SortPairs(nullptr, temp_bytes, as<std::uint64_t>(keys_in),
                                          as<std::uint64_t>(keys_out), as<std::uint32_t>(index_in),
                                          as<std::uint32_t>(index_out), n, 0, 6 * ray_key_bits),
          "cub::DeviceRadixSort::SortPairs (size query)");
    reserve(sort_temp, temp_bytes);
    check(cub::DeviceRadixSort::SortPairs(sort_temp.data(), temp_bytes, as<std::uint64_t>(keys_in),
                                          as<std::uint64_t>(keys_out), as<std::uint32_t>(index_in),
                                          as<std::uint32_t>(index_out), n, 0, 6 * ray_key_bits),
          "cub::DeviceRadixSort::SortPairs");
    a.order = as<const std::uint32_t>(index_out);
  }
  const auto launch = [&](auto plain, auto persistent) {
    if (config.persistent) {
      reserve(counter, sizeof(std::uint32_t));
      check(cudaMemset(counter.data(), 0, sizeof(std::uint32_t)), "cudaMemset");
      a.next = as<std::uint32_t>(counter);
      int per_sm = 0;
      check(cudaOccupancyMaxActiveBlocksPerMultiprocessor(&per_sm, persistent, block_size, 0),
            "cudaOccupancyMaxActiveBlocksPerMultiprocessor");
      persistent<<<unsigned(std::max(1, per_sm) * sm_count), block_size>>>(a);
    } else {
      plain<<<blocks_for(n), block_size>>>(a);
    }
  };
  if (config.speculative)
    launch(trace_kernel<Policy, true>, trace_persistent_kernel<Policy, true>);
  else
    launch(trace_kernel<Policy, false>, trace_persistent_kernel<Policy, false>);
  check(cudaGetLastError(), "trace kernel launch");
  check(cudaDeviceSynchronize(), "trace kernel");
}

DeviceBvh2::DeviceBvh2(const GpuBvh2& bvh) : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  check(cudaGetDevice(&m.device), "cudaGetDevice");
  cudaDeviceProp prop{};
  check(cudaGetDeviceProperties(&prop, m.device), "cudaGetDeviceProperties");
  m.sm_count = prop.multiProcessorCount;
  m.name = std::string(prop.name) + " (sm_" + std::to_string(prop.major) +
           std::to_string(prop.minor) + ", " + std::to_string(prop.multiProcessorCount) + " SMs)";
  m.node_count = bvh.nodes.size();
  m.bounds = bvh.bounds;
  m.nodes = DeviceBuffer(bvh.nodes.size() * sizeof(GpuBvh2Node));
  m.nodes.upload(bvh.nodes.data(), m.nodes.size());
  m.tris = DeviceBuffer(bvh.tris.size() * sizeof(GpuTriangle));
  m.tris.upload(bvh.tris.data(), m.tris.size());
}

DeviceBvh2::~DeviceBvh2() = default;

void DeviceBvh2::intersect_device(const RayBatchView& rays, const HitBatchView& hits,
                                  const TraceConfig& config) const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  impl_->run<ClosestHit>(rays, hits, nullptr, config);
}

void DeviceBvh2::occluded_device(const RayBatchView& rays, std::uint8_t* out,
                                 const TraceConfig& config) const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  impl_->run<AnyHit>(rays, {}, out, config);
}

namespace {

/// The host rays copied into one device buffer; the view points into it.
RayBatchView upload_rays(const RayBatchView& rays, DeviceBuffer& buffer) {
  const std::size_t n = rays.count, row = 3 * n * sizeof(float);
  const std::size_t tmin_n = rays.tmin_stride ? n : 1, tmax_n = rays.tmax_stride ? n : 1;
  reserve(buffer, 2 * row + (tmin_n + tmax_n) * sizeof(float));
  buffer.upload(rays.origins, row, 0);
  buffer.upload(rays.directions, row, row);
  buffer.upload(rays.tmin, tmin_n * sizeof(float), 2 * row);
  buffer.upload(rays.tmax, tmax_n * sizeof(float), 2 * row + tmin_n * sizeof(float));
  RayBatchView d = rays;
  char* base = static_cast<char*>(buffer.data());
  d.origins = reinterpret_cast<const float*>(base);
  d.directions = reinterpret_cast<const float*>(base + row);
  d.tmin = reinterpret_cast<const float*>(base + 2 * row);
  d.tmax = reinterpret_cast<const float*>(base + 2 * row + tmin_n * sizeof(float));
  return d;
}

}  // namespace

void DeviceBvh2::intersect(const RayBatchView& rays, const HitBatchView& hits,
                           const TraceConfig& config) const {
  if (rays.count == 0) return;
  std::lock_guard<std::mutex> lock(impl_->mutex);
  Impl& m = *impl_;
  check(cudaSetDevice(m.device), "cudaSetDevice");
  const RayBatchView d = upload_rays(rays, m.ray_copy);
  const std::size_t n = rays.count, column = n * sizeof(float);
  reserve(m.result_copy, 4 * column);
  char* base = static_cast<char*>(m.result_copy.data());
  const HitBatchView dh{reinterpret_cast<float*>(base), reinterpret_cast<std::int32_t*>(base + column),
                        hits.u ? reinterpret_cast<float*>(base + 2 * column) : nullptr,
                        hits.v ? reinterpret_cast<float*>(base + 3 * column) : nullptr};
  m.run<ClosestHit>(d, dh, nullptr, config);
  m.result_copy.download(hits.t, column, 0);
  m.result_copy.download(hits.prim, column, column);
  if (hits.u) m.result_copy.download(hits.u, column, 2 * column);
  if (hits.v) m.result_copy.download(hits.v, column, 3 * column);
}

void DeviceBvh2::occluded(const RayBatchView& rays, std::uint8_t* out,
                          const TraceConfig& config) const {
  if (rays.count == 0) return;
  std::lock_guard<std::mutex> lock(impl_->mutex);
  Impl& m = *impl_;
  check(cudaSetDevice(m.device), "cudaSetDevice");
  const RayBatchView d = upload_rays(rays, m.ray_copy);
  reserve(m.result_copy, rays.count);
  m.run<AnyHit>(d, {}, as<std::uint8_t>(m.result_copy), config);
  m.result_copy.download(out, rays.count);
}

std::size_t DeviceBvh2::device_bytes() const { return impl_->nodes.size() + impl_->tris.size(); }

std::string DeviceBvh2::device_name() const { return impl_->name; }

}  // namespace hitscan::cuda
