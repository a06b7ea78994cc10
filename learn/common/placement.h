#pragma once
// What runs where (DESIGN.md section 3: the backend is chosen once and passed down): the
// programs parse --gpu-backend into gpu::BackendKind, and decide_placement turns that one
// choice into the torch device of the networks and the kernel backend of the geometry kernels,
// resolving "auto" for both at once. Nothing below this sees the user's string.
//
// Networks run on LibTorch's CUDA device for cuda, and for auto when this LibTorch has CUDA and
// sees a GPU; on the CPU otherwise (LibTorch has no Vulkan training path, so vulkan moves only
// the kernels). Kernels run on the backend named; auto takes what gpu::make_backend's auto
// picks (a CUDA device, else a Vulkan GPU, else cpu).

#include <memory>
#include <string>

#include <torch/torch.h>

#include "gpu/backend.h"

namespace arapd::learn {

struct Placement {
  torch::Device network{torch::kCPU};                 // where the networks run
  gpu::BackendKind kernels = gpu::BackendKind::kCpu;  // cpu, vulkan or cuda: never auto
  std::string why;  // one line: which device runs the networks and which the kernels, and why
};

// Decides from the user's choice. Throws geometry::InputError for cuda when this LibTorch build
// has no CUDA or sees no GPU (the message says which). auto never fails for lack of a GPU; it
// makes a kernel backend once to learn which one gpu::make_backend picks.
Placement decide_placement(gpu::BackendKind choice);

// The kernel backend of a placement. Throws geometry::InputError naming --gpu-backend when it
// cannot be made (no Vulkan device, no usable CUDA device; gpu::make_backend's message).
std::unique_ptr<gpu::Backend> make_kernel_backend(const Placement& placement);

}  // namespace arapd::learn
