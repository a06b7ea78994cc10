// Tests of learn/common/placement.h: one decision of where networks and kernels run, auto
// resolved for both, and the errors that name --gpu-backend.
#include "learn/common/placement.h"

#include <gtest/gtest.h>

#include <string>

#include "geometry/core/error.h"
#include "gpu/make_backend.h"

namespace arapd::learn {
namespace {

bool says(const Placement& p, const std::string& text) {
  return p.why.find(text) != std::string::npos;
}

TEST(Placement, CpuAndVulkanKeepTheNetworksOnTheCpu) {
  const Placement cpu = decide_placement(gpu::BackendKind::kCpu);
  EXPECT_EQ(cpu.network, torch::Device(torch::kCPU));
  EXPECT_EQ(cpu.kernels, gpu::BackendKind::kCpu);
  EXPECT_TRUE(says(cpu, "networks on cpu")) << cpu.why;
  EXPECT_TRUE(says(cpu, "geometry kernels on cpu")) << cpu.why;
  EXPECT_EQ(make_kernel_backend(cpu)->name(), "cpu");

  // Deciding needs no device: the kernel backend is made only when asked for.
  const Placement vulkan = decide_placement(gpu::BackendKind::kVulkan);
  EXPECT_EQ(vulkan.network, torch::Device(torch::kCPU));
  EXPECT_EQ(vulkan.kernels, gpu::BackendKind::kVulkan);
  EXPECT_TRUE(says(vulkan, "no Vulkan training path")) << vulkan.why;
  EXPECT_TRUE(says(vulkan, "geometry kernels on vulkan")) << vulkan.why;
}

TEST(Placement, AutoIsResolvedForNetworksAndKernels) {
  const Placement p = decide_placement(gpu::BackendKind::kAuto);
  EXPECT_NE(p.kernels, gpu::BackendKind::kAuto);
  EXPECT_EQ(p.network.is_cuda(), torch::cuda::is_available()) << p.why;
  // The backend it names is the one gpu::make_backend's auto picked.
  EXPECT_EQ(make_kernel_backend(p)->name(), gpu::backend_kind_name(p.kernels));
  EXPECT_EQ(gpu::make_backend(gpu::BackendKind::kAuto)->name(), gpu::backend_kind_name(p.kernels));
  EXPECT_TRUE(says(p, "auto")) << p.why;
}

TEST(Placement, CudaWithoutACudaLibTorchNamesTheOption) {
  if (torch::cuda::is_available()) GTEST_SKIP() << "this LibTorch sees a CUDA device";
  try {
    decide_placement(gpu::BackendKind::kCuda);
    FAIL() << "expected an InputError";
  } catch (const geometry::InputError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("--gpu-backend cuda"), std::string::npos) << message;
    EXPECT_NE(message.find("no usable CUDA device"), std::string::npos) << message;
  }
}

}  // namespace
}  // namespace arapd::learn
