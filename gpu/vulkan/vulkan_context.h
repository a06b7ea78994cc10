#pragma once
// The Vulkan runtime of the vulkan backend: instance, the chosen physical device, a logical
// device with one compute queue, and one reusable command buffer for one-shot submissions.
// Every Vulkan object has exactly one move-only owner (vk::raii); members are declared in
// creation order so they are destroyed in reverse.
//
// Device selection: among devices with Vulkan >= 1.1 and a compute queue family, discrete GPU >
// integrated GPU > virtual GPU > CPU (lavapipe) > other, ties in enumeration order. The
// environment variable ARAPD_VK_DEVICE forces one: a decimal index into the enumeration order,
// or a case-insensitive substring of the device name (e.g. "llvmpipe").

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <vulkan/vulkan_raii.hpp>

#include "gpu/list_vulkan_devices.h"

namespace arapd::gpu {

class VulkanContext {
 public:
  // Creates the instance and picks a device as described above. Throws std::runtime_error when
  // there is no Vulkan 1.1 loader, no usable device, or ARAPD_VK_DEVICE matches none (the
  // message lists the devices found).
  VulkanContext();
  VulkanContext(const VulkanContext&) = delete;
  VulkanContext& operator=(const VulkanContext&) = delete;

  const vk::raii::Device& device() const { return device_; }
  const vk::PhysicalDeviceLimits& limits() const { return properties_.limits; }
  // The picked device, and why it was picked ("ARAPD_VK_DEVICE=..." or the ranking).
  const VulkanDeviceInfo& info() const { return info_; }
  const std::string& selection_reason() const { return selection_reason_; }

  // A memory type allowed by `type_bits` with all `required` flags, preferring one that also
  // has all `preferred` flags. Throws std::runtime_error when none has the required flags.
  std::uint32_t find_memory_type(std::uint32_t type_bits, vk::MemoryPropertyFlags required,
                                 vk::MemoryPropertyFlags preferred) const;
  // The property flags of memory type `type` (< memoryTypeCount).
  vk::MemoryPropertyFlags memory_type_flags(std::uint32_t type) const {
    return memory_properties_.memoryTypes[type].propertyFlags;
  }

  // minImportedHostPointerAlignment where the device offers VK_EXT_external_memory_host (it is
  // then enabled), else 0: see import_host_memory in gpu/vulkan/vulkan_buffer.h.
  vk::DeviceSize host_import_alignment() const { return host_import_alignment_; }

  // Records commands with `record` into the context's command buffer, submits them to the
  // compute queue and waits for completion (one-shot: the buffer is reset for the next call).
  void submit_and_wait(const std::function<void(const vk::raii::CommandBuffer&)>& record);

 private:
  vk::raii::Context context_;
  vk::raii::Instance instance_{nullptr};
  vk::raii::PhysicalDevice physical_device_{nullptr};
  vk::PhysicalDeviceProperties properties_;
  vk::PhysicalDeviceMemoryProperties memory_properties_;
  VulkanDeviceInfo info_;
  std::string selection_reason_;
  std::uint32_t queue_family_ = 0;
  vk::DeviceSize host_import_alignment_ = 0;
  vk::raii::Device device_{nullptr};
  vk::raii::Queue queue_{nullptr};
  vk::raii::CommandPool command_pool_{nullptr};
  vk::raii::CommandBuffer command_buffer_{nullptr};
  vk::raii::Fence fence_{nullptr};
};

}  // namespace arapd::gpu
