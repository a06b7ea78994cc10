#include "gpu/cuda/cuda_context.h"

#include <algorithm>
#include <cstdlib>
#include <stdexcept>

#include "geometry/kernels/marching_cubes_table.h"

namespace arapd::gpu {

using cuda::check;

[[noreturn]] void throw_no_device(const std::string& why) {
  throw std::runtime_error("no usable CUDA device (" + why + ")");
}

CudaContext::CudaContext(int requested) {
  int count = 0;
  const cudaError_t err = cudaGetDeviceCount(&count);
  if (err != cudaSuccess) {
    cudaGetLastError();  // clear the sticky error
    throw_no_device(std::string("cudaGetDeviceCount: ") + cudaGetErrorString(err));
  }
  if (count == 0) throw_no_device("the driver reports no CUDA device");
  device = requested;
  if (device < 0) {
    device = 0;
    const char* env = std::getenv("ARAPD_CUDA_DEVICE");
    if (env != nullptr && *env != '\0') {
      char* end = nullptr;
      const long v = std::strtol(env, &end, 10);
      if (end == env || *end != '\0' || v < 0) {
        throw_no_device(std::string("ARAPD_CUDA_DEVICE=") + env + " is not a device index");
      }
      device = static_cast<int>(v);
    }
  }
  if (device >= count) {
    throw_no_device("device " + std::to_string(device) + " asked for, " + std::to_string(count) +
                    " present");
  }
  check(cudaGetDeviceProperties(&props, device), "cudaGetDeviceProperties");
  DeviceGuard guard(device);
  try {
    cuda::probe_kernels();
  } catch (const std::runtime_error& e) {
    throw_no_device(std::string(props.name) + ", sm_" + std::to_string(props.major) +
                    std::to_string(props.minor) + ": " + e.what() +
                    "; rebuild with CMAKE_CUDA_ARCHITECTURES including " +
                    std::to_string(props.major) + std::to_string(props.minor));
  }
  check(cudaStreamCreate(&stream), "cudaStreamCreate");
  try {
    upload_table();
  } catch (...) {  // the destructor does not run for a constructor that throws
    for (DeviceBuffer& b : slots) {
      if (b.ptr != nullptr) cudaFree(b.ptr);
    }
    cudaStreamDestroy(stream);
    throw;
  }
}

void CudaContext::upload_table() {
  const geometry::MarchingCubesTable& t = geometry::marching_cubes_table();
  std::uint8_t table[cuda::kMcTableBytes];
  for (int c = 0; c < 256; ++c) {
    table[c] = t.num_triangles[c];
    for (int e = 0; e < 15; ++e)
      table[256 + 15 * c + e] = static_cast<std::uint8_t>(t.triangles[c][e]);
  }
  for (int e = 0; e < geometry::kCubeEdges; ++e) {
    table[256 + 256 * 15 + e] = static_cast<std::uint8_t>(geometry::kCubeEdgeCorner[e][0]);
  }
  upload(kTable, table, sizeof table);
  sync("marching cubes table upload");
}

CudaContext::~CudaContext() {
  // Frees on this backend's device, then gives the caller its current device back.
  int previous = device;
  cudaGetDevice(&previous);
  cudaSetDevice(device);
  for (DeviceBuffer& b : slots) {
    if (b.ptr != nullptr) cudaFree(b.ptr);
  }
  if (stream != nullptr) cudaStreamDestroy(stream);
  cudaSetDevice(previous);
}

void* CudaContext::buffer(Slot slot, std::size_t bytes) {
  DeviceBuffer& b = slots[slot];
  bytes = std::max<std::size_t>(bytes, 16);
  if (b.bytes >= bytes) return b.ptr;
  if (b.ptr != nullptr) {
    check(cudaStreamSynchronize(stream), "cudaStreamSynchronize before reallocation");
    check(cudaFree(b.ptr), "cudaFree");
    b = {};
  }
  const cudaError_t err = cudaMalloc(&b.ptr, bytes);
  if (err != cudaSuccess) {
    cudaGetLastError();
    b = {};
    throw std::runtime_error("cuda: cudaMalloc of " + std::to_string(bytes) + " bytes on " +
                             props.name + ": " + cudaGetErrorString(err));
  }
  b.bytes = bytes;
  ++allocations;
  return b.ptr;
}

void CudaContext::use_adjacency(const geometry::Adjacency& adjacency, cudaStream_t s,
                                const std::int32_t** offsets, const std::int32_t** neighbors) {
  static_assert(sizeof(geometry::Index) == sizeof(std::int32_t), "CSR words are int32");
  if (!adjacency_cached || cached_adjacency.offsets != adjacency.offsets ||
      cached_adjacency.neighbors != adjacency.neighbors) {
    adjacency_cached = false;
    void* o = buffer(kOffsets, adjacency.offsets.size() * sizeof(std::int32_t));
    void* n = buffer(kNeighbors, adjacency.neighbors.size() * sizeof(std::int32_t));
    check(
        cudaMemcpyAsync(o, adjacency.offsets.data(),
                        adjacency.offsets.size() * sizeof(std::int32_t), cudaMemcpyHostToDevice, s),
        "adjacency upload");
    if (!adjacency.neighbors.empty()) {
      check(cudaMemcpyAsync(n, adjacency.neighbors.data(),
                            adjacency.neighbors.size() * sizeof(std::int32_t),
                            cudaMemcpyHostToDevice, s),
            "adjacency upload");
    }
    // Pageable copies are staged before cudaMemcpyAsync returns, so the host copy below may
    // change afterwards without affecting the device.
    cached_adjacency = adjacency;
    adjacency_cached = true;
  }
  *offsets = static_cast<const std::int32_t*>(slots[kOffsets].ptr);
  *neighbors = static_cast<const std::int32_t*>(slots[kNeighbors].ptr);
}

}  // namespace arapd::gpu
