#include "gpu/list_vulkan_devices.h"

// With Vulkan, list_vulkan_devices is in gpu/vulkan/vulkan_context.cpp, beside the instance
// set-up and device description it shares with VulkanContext.

namespace arapd::gpu {

#if !ARAPD_WITH_VULKAN
std::vector<VulkanDeviceInfo> list_vulkan_devices() {
  return {};
}
#endif

}  // namespace arapd::gpu
