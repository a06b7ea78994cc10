#include "learn/common/placement.h"

#include <stdexcept>

#include "geometry/core/error.h"
#include "gpu/make_backend.h"

namespace arapd::learn {
namespace {

// The networks' device for `choice`, and `note` saying why.
torch::Device network_device(gpu::BackendKind choice, std::string& note) {
  switch (choice) {
    case gpu::BackendKind::kCpu:
      note = "networks on cpu";
      return torch::kCPU;
    case gpu::BackendKind::kVulkan:
      note = "networks on cpu (LibTorch has no Vulkan training path)";
      return torch::kCPU;
    case gpu::BackendKind::kCuda:
    case gpu::BackendKind::kAuto:
      break;
  }
  if (torch::cuda::is_available()) {
    note = "networks on cuda:0 (" + std::to_string(torch::cuda::device_count()) +
           " CUDA device(s) visible)";
    return torch::Device(torch::kCUDA, 0);
  }
  if (choice == gpu::BackendKind::kAuto) {
    note = "networks on cpu (auto: this LibTorch build has no CUDA device available)";
    return torch::kCPU;
  }
  throw geometry::InputError(
      "--gpu-backend cuda: this LibTorch build has no usable CUDA device (the Debian LibTorch "
      "is CPU-only; build against the LibTorch inside a CUDA PyTorch package, DESIGN.md section "
      "8)");
}

}  // namespace

Placement decide_placement(gpu::BackendKind choice) {
  Placement placement;
  std::string network_note;
  placement.network = network_device(choice, network_note);
  std::string kernel_note = std::string("asked for ") + gpu::backend_kind_name(choice);
  placement.kernels = choice;
  if (choice == gpu::BackendKind::kAuto) {
    // gpu::make_backend decides auto (environment, CUDA devices, Vulkan GPUs): ask it once and
    // keep its answer, so the kernels never decide again.
    const std::unique_ptr<gpu::Backend> picked = gpu::make_backend(choice);
    for (const gpu::BackendKind kind :
         {gpu::BackendKind::kCpu, gpu::BackendKind::kVulkan, gpu::BackendKind::kCuda})
      if (picked->name() == gpu::backend_kind_name(kind)) placement.kernels = kind;
    kernel_note = picked->selection_message();
  }
  placement.why = network_note + "; geometry kernels on " +
                  gpu::backend_kind_name(placement.kernels) + " (" + kernel_note + ")";
  return placement;
}

std::unique_ptr<gpu::Backend> make_kernel_backend(const Placement& placement) {
  try {
    return gpu::make_backend(placement.kernels);
  } catch (const std::runtime_error& e) {
    throw geometry::InputError(std::string("--gpu-backend ") +
                               gpu::backend_kind_name(placement.kernels) + ": " + e.what());
  }
}

}  // namespace arapd::learn
