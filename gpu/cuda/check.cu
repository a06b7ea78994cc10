// Turning CUDA errors into exceptions for the launchers of gpu/cuda/kernels.h.

#include <stdexcept>
#include <string>

#include "gpu/cuda/kernels.h"

namespace arapd::gpu::cuda {

void check(cudaError_t err, const char* what) {
  if (err == cudaSuccess) return;
  throw std::runtime_error(std::string("cuda: ") + what + ": " + cudaGetErrorName(err) + ": " +
                           cudaGetErrorString(err));
}

}  // namespace arapd::gpu::cuda
