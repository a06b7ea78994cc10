#pragma once
// Shared fixture of the Vulkan kernel tests: a Vulkan backend and the cpu backend it is compared
// with. Skips, with a message, in builds without Vulkan and where no Vulkan device exists at all
// (CI has lavapipe, so there the tests run).

#include <gtest/gtest.h>

#include <memory>

#include "gpu/backend.h"
#include "gpu/cpu/cpu_backend.h"
#include "gpu/list_vulkan_devices.h"
#include "gpu/make_backend.h"

namespace arapd::gpu::testing {

class VulkanFixture : public ::testing::Test {
 protected:
  void SetUp() override {
#if !ARAPD_WITH_VULKAN
    GTEST_SKIP() << "built without Vulkan (ARAPD_WITH_VULKAN=OFF); Vulkan kernels not tested";
#endif
    bool any = false;
    for (const auto& d : list_vulkan_devices()) any = any || d.usable;
    if (!any) GTEST_SKIP() << "no Vulkan device (not even lavapipe); Vulkan kernels not tested";
    vulkan_ = make_backend(BackendKind::kVulkan);
  }

  CpuBackend cpu_;
  std::unique_ptr<Backend> vulkan_;
};

}  // namespace arapd::gpu::testing
