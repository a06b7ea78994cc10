#include "gpu/list_cuda_devices.h"

#if ARAPD_WITH_CUDA
#include <cuda_runtime_api.h>
#endif

namespace arapd::gpu {

#if ARAPD_WITH_CUDA
std::vector<CudaDeviceInfo> list_cuda_devices(std::string* why) {
  std::vector<CudaDeviceInfo> out;
  int count = 0;
  const cudaError_t err = cudaGetDeviceCount(&count);
  if (err != cudaSuccess) {
    cudaGetLastError();
    if (why) *why = std::string("cudaGetDeviceCount: ") + cudaGetErrorString(err);
    return out;
  }
  if (count == 0 && why) *why = "the driver reports no CUDA device";
  for (int d = 0; d < count; ++d) {
    cudaDeviceProp p{};
    if (cudaGetDeviceProperties(&p, d) != cudaSuccess) {
      cudaGetLastError();
      continue;
    }
    out.push_back({d, p.name, p.major, p.minor, static_cast<std::int64_t>(p.totalGlobalMem)});
  }
  return out;
}
#else
std::vector<CudaDeviceInfo> list_cuda_devices(std::string* why) {
  if (why) *why = "this build has no CUDA (ARAPD_WITH_CUDA=OFF)";
  return {};
}
#endif

}  // namespace arapd::gpu
