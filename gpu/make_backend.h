#pragma once
// The backend factory: the one place that knows the concrete backends (gpu/cpu/cpu_backend.h,
// gpu/vulkan/vulkan_backend.h, gpu/cuda/cuda_backend.h). Callers choose a BackendKind once
// (parse_backend_kind in gpu/backend.h) and hold the result as a gpu::Backend.

#include <memory>

#include "gpu/backend.h"

namespace arapd::gpu {

// Makes the backend of `kind`. kVulkan throws std::runtime_error when the build has no Vulkan or
// no usable Vulkan device exists (the message says what was looked for and what was found);
// kCuda throws std::runtime_error "no usable CUDA device (<reason>)" when the build has no CUDA,
// no driver or device is there, or the kernels were not built for the device's architecture;
// kAuto never fails for lack of a GPU: ARAPD_VK_DEVICE forces Vulkan; else a usable CUDA device
// is taken; else Vulkan on a discrete or integrated GPU; else cpu (a cpu-type Vulkan device such
// as lavapipe does not count). selection_message() says what was picked and why.
std::unique_ptr<Backend> make_backend(BackendKind kind);

}  // namespace arapd::gpu
