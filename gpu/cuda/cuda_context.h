#pragma once
// The runtime of the cuda backend (gpu/cuda/cuda_backend.h): the device, its stream, a pool of
// device buffers by slot that repeated calls reuse, the marching cubes case table and the cached
// CSR adjacency on the device. Internal to gpu/cuda/ (the backend's per-family host files,
// gpu/cuda/*_host.cpp, use it).

#include <cstddef>
#include <cstdint>
#include <string>

#include <cuda_runtime_api.h>

#include "geometry/mesh/adjacency.h"
#include "gpu/cuda/kernels.h"

namespace arapd::gpu {

// Restores the caller's current device when a call is done.
class DeviceGuard {
 public:
  explicit DeviceGuard(int device) {
    cuda::check(cudaGetDevice(&previous_), "cudaGetDevice");
    if (previous_ != device) cuda::check(cudaSetDevice(device), "cudaSetDevice");
  }
  ~DeviceGuard() { cudaSetDevice(previous_); }
  DeviceGuard(const DeviceGuard&) = delete;
  DeviceGuard& operator=(const DeviceGuard&) = delete;

 private:
  int previous_ = 0;
};

// One growable device allocation; the pool's slots.
struct DeviceBuffer {
  void* ptr = nullptr;
  std::size_t bytes = 0;
};

// Throws std::runtime_error("no usable CUDA device (<why>)").
[[noreturn]] void throw_no_device(const std::string& why);

struct CudaContext {
  // What each pool slot holds; a call uses each slot at most once.
  enum Slot {
    kIn,         // percentile values; fit P; marching cubes values; chamfer A
    kIn2,        // fit Q; chamfer B
    kPairs,      // fit pairs; chamfer pairs
    kOut,        // percentile out; fit maps; marching cubes V; chamfer sums
    kOut2,       // fit residuals; marching cubes F; chamfer measure
    kScratch,    // marching cubes counts; chamfer partials
    kScratch2,   // marching cubes scan temporary storage
    kTotals,     // marching cubes totals (3 uint64)
    kOffsets,    // cached CSR offsets
    kNeighbors,  // cached CSR neighbours
    kTable,      // marching cubes case table (uploaded once)
    kNumSlots
  };

  int device = 0;
  cudaDeviceProp props{};
  cudaStream_t stream = nullptr;
  DeviceBuffer slots[kNumSlots];
  std::int64_t allocations = 0;
  // The adjacency whose CSR arrays sit in kOffsets / kNeighbors.
  geometry::Adjacency cached_adjacency;
  bool adjacency_cached = false;

  // Uses CUDA device `requested`, or when requested < 0 the one ARAPD_CUDA_DEVICE names, or
  // device 0; creates the stream and uploads the case table. Throws as throw_no_device where
  // the device is missing or cannot run this build's kernels.
  explicit CudaContext(int requested);
  ~CudaContext();
  CudaContext(const CudaContext&) = delete;
  CudaContext& operator=(const CudaContext&) = delete;

  // The marching cubes case table, as the bytes gpu/cuda/kernels.h describes.
  void upload_table();

  // The device memory of `slot`, at least `bytes` (>= 1) long; reallocated only when it grows.
  // Waits for the stream before freeing, since earlier work may still use the old memory.
  void* buffer(Slot slot, std::size_t bytes);

  template <typename T>
  T* buffer_as(Slot slot, std::size_t count) {
    return static_cast<T*>(buffer(slot, count * sizeof(T)));
  }

  void* upload(Slot slot, const void* host, std::size_t bytes) {
    void* d = buffer(slot, bytes);
    if (bytes > 0) {
      cuda::check(cudaMemcpyAsync(d, host, bytes, cudaMemcpyHostToDevice, stream), "upload");
    }
    return d;
  }

  void download(void* host, const void* device_ptr, std::size_t bytes) {
    if (bytes > 0) {
      cuda::check(cudaMemcpyAsync(host, device_ptr, bytes, cudaMemcpyDeviceToHost, stream),
                  "download");
    }
  }

  void sync(const char* what) { cuda::check(cudaStreamSynchronize(stream), what); }

  cudaStream_t stream_of(void* s) const {
    return s != nullptr ? static_cast<cudaStream_t>(s) : stream;
  }

  // The CSR arrays of `adjacency` on the device, uploaded only when it differs from the cached one.
  void use_adjacency(const geometry::Adjacency& adjacency, cudaStream_t s,
                     const std::int32_t** offsets, const std::int32_t** neighbors);
};

}  // namespace arapd::gpu
