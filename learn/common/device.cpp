#include "learn/common/device.h"

#include <dlfcn.h>

#include <thread>

#include <Eigen/Core>

#include "geometry/core/error.h"

namespace arapd::learn {

torch::Device network_device(const std::string& gpu_backend, std::string* note) {
  auto say = [&](const std::string& text) {
    if (note) *note = text;
  };
  if (gpu_backend == "cpu") {
    say("networks on cpu");
    return torch::kCPU;
  }
  if (gpu_backend == "vulkan") {
    say("networks on cpu (LibTorch has no Vulkan training path); geometry kernels on vulkan");
    return torch::kCPU;
  }
  if (gpu_backend == "cuda" || gpu_backend == "auto") {
    if (torch::cuda::is_available()) {
      say("networks on cuda:0 (" + std::to_string(torch::cuda::device_count()) +
          " CUDA device(s) visible)");
      return torch::Device(torch::kCUDA, 0);
    }
    if (gpu_backend == "auto") {
      say("networks on cpu (auto: this LibTorch build has no CUDA device available)");
      return torch::kCPU;
    }
    throw geometry::InputError(
        "--gpu-backend cuda: this LibTorch build has no usable CUDA device (the Debian LibTorch "
        "is CPU-only; build against the LibTorch inside a CUDA PyTorch package, DESIGN.md section "
        "8)");
  }
  throw geometry::InputError("--gpu-backend: '" + gpu_backend +
                             "' is not one of cpu, vulkan, cuda, auto");
}

int set_torch_threads(int threads) {
  const int count =
      threads > 0 ? threads : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  torch::set_num_threads(count);
  // OpenBLAS (behind libblas.so.3 when libopenblas0-openmp is installed) otherwise threads every
  // product over all cores on its own, on top of LibTorch's threads; its skinny products (24000 x
  // 16 times 16 x 16 in a Chebyshev layer) then run ~1.4x slower. Looked up at run time: the
  // reference BLAS has no such symbol.
  using SetThreads = void (*)(int);
  if (auto set_blas = reinterpret_cast<SetThreads>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads")))
    set_blas(count);
  Eigen::setNbThreads(count);  // the sparse products of learn/common/tensor_convert.h
  return count;
}

}  // namespace arapd::learn
