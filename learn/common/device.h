#pragma once
// Where the networks run, from the programs' --gpu-backend (DESIGN.md section 3: the backend is
// chosen once and passed down). The geometry kernels follow gpu::make_backend; the networks run on
// LibTorch's CUDA device for "cuda" (and "auto" when this LibTorch has CUDA and sees a GPU), and
// on the CPU otherwise: LibTorch has no Vulkan training path, so "vulkan" moves only the kernels.

#include <string>

#include <torch/torch.h>

namespace arapd::learn {

// "cpu" | "vulkan" | "cuda" | "auto" -> the torch device of the networks. `note` receives a one-
// line account of the choice. Throws geometry::InputError for another name, and for "cuda" when
// this LibTorch build has no CUDA or sees no GPU (the message says which).
torch::Device network_device(const std::string& gpu_backend, std::string* note = nullptr);

// Sets LibTorch's intra-op threads, and OpenBLAS's and Eigen's to match: `threads` > 0 as given,
// else the hardware thread count (LibTorch here starts at 1). Returns the count set. On this
// project's 2-core machine the small networks of the demo config train faster on one thread
// (docs/benchmarks.md), which is why configs/demo.toml and tiny.toml say threads = 1.
int set_torch_threads(int threads);

}  // namespace arapd::learn
