#pragma once
// What Vulkan devices there are (make_backend's kAuto choice and the tests ask). Free of Vulkan
// types; in builds without Vulkan the list is empty.

#include <string>
#include <vector>

namespace arapd::gpu {

// One Vulkan physical device as the loader reports it.
struct VulkanDeviceInfo {
  int index = 0;  // position in vkEnumeratePhysicalDevices order (what ARAPD_VK_DEVICE=<n> means)
  std::string
      name;  // VkPhysicalDeviceProperties::deviceName, e.g. "llvmpipe (LLVM 15.0.6, 256 bits)"
  std::string type;     // "discrete", "integrated", "virtual", "cpu" or "other"
  bool usable = false;  // Vulkan >= 1.1 with a compute queue family
};

// The Vulkan devices present; empty when the build has no Vulkan, the loader or an ICD is
// missing, or no device exists. Never throws.
std::vector<VulkanDeviceInfo> list_vulkan_devices();

}  // namespace arapd::gpu
