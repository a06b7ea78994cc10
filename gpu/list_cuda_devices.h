#pragma once
// What CUDA devices there are (make_backend's kAuto choice and the tests ask). Free of CUDA
// types; in builds without CUDA the list is empty and says why.

#include <cstdint>
#include <string>
#include <vector>

namespace arapd::gpu {

// One CUDA device as the runtime reports it.
struct CudaDeviceInfo {
  int index = 0;                  // CUDA device index (what ARAPD_CUDA_DEVICE=<n> means)
  std::string name;               // cudaDeviceProp::name, e.g. "NVIDIA H100 80GB HBM3"
  int major = 0;                  // compute capability, e.g. 9 ...
  int minor = 0;                  // ... 0 for sm_90
  std::int64_t memory_bytes = 0;  // total global memory
};

// The CUDA devices present; empty when the build has no CUDA, no driver is loaded or no device
// exists, and then *why (when given) says which. Never throws.
std::vector<CudaDeviceInfo> list_cuda_devices(std::string* why = nullptr);

}  // namespace arapd::gpu
