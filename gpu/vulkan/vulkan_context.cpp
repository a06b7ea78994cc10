#include "gpu/vulkan/vulkan_context.h"

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <optional>
#include <stdexcept>
#include <string>

namespace arapd::gpu {
namespace {

constexpr std::uint32_t kApiVersion = VK_API_VERSION_1_1;  // shaders target vulkan1.1 SPIR-V

const char* type_name(vk::PhysicalDeviceType type) {
  switch (type) {
    case vk::PhysicalDeviceType::eDiscreteGpu:
      return "discrete";
    case vk::PhysicalDeviceType::eIntegratedGpu:
      return "integrated";
    case vk::PhysicalDeviceType::eVirtualGpu:
      return "virtual";
    case vk::PhysicalDeviceType::eCpu:
      return "cpu";
    default:
      return "other";
  }
}

// Lower is preferred: discrete > integrated > virtual > cpu (lavapipe) > other.
int type_rank(vk::PhysicalDeviceType type) {
  switch (type) {
    case vk::PhysicalDeviceType::eDiscreteGpu:
      return 0;
    case vk::PhysicalDeviceType::eIntegratedGpu:
      return 1;
    case vk::PhysicalDeviceType::eVirtualGpu:
      return 2;
    case vk::PhysicalDeviceType::eCpu:
      return 3;
    default:
      return 4;
  }
}

// A compute queue family, preferring one without graphics (a dedicated compute queue).
std::optional<std::uint32_t> compute_family(const vk::raii::PhysicalDevice& device) {
  const auto families = device.getQueueFamilyProperties();
  std::optional<std::uint32_t> any;
  for (std::uint32_t f = 0; f < families.size(); ++f) {
    const auto flags = families[f].queueFlags;
    if (!(flags & vk::QueueFlagBits::eCompute) || families[f].queueCount == 0) continue;
    if (!(flags & vk::QueueFlagBits::eGraphics)) return f;
    if (!any) any = f;
  }
  return any;
}

vk::raii::Instance make_instance(const vk::raii::Context& context) {
  if (context.enumerateInstanceVersion() < kApiVersion) {
    throw std::runtime_error(
        "vulkan: the Vulkan loader supports only instance version " +
        std::to_string(VK_API_VERSION_MAJOR(context.enumerateInstanceVersion())) + "." +
        std::to_string(VK_API_VERSION_MINOR(context.enumerateInstanceVersion())) + ", need 1.1");
  }
  const vk::ApplicationInfo app("arapd", 1, "arapd", 1, kApiVersion);
  return vk::raii::Instance(context, vk::InstanceCreateInfo({}, &app));
}

std::vector<VulkanDeviceInfo> describe(const vk::raii::PhysicalDevices& devices) {
  std::vector<VulkanDeviceInfo> out;
  for (std::size_t i = 0; i < devices.size(); ++i) {
    const auto props = devices[i].getProperties();
    VulkanDeviceInfo info;
    info.index = static_cast<int>(i);
    info.name = props.deviceName.data();
    info.type = type_name(props.deviceType);
    info.usable = props.apiVersion >= kApiVersion && compute_family(devices[i]).has_value();
    out.push_back(std::move(info));
  }
  return out;
}

std::string list_text(const std::vector<VulkanDeviceInfo>& infos) {
  if (infos.empty()) return "none";
  std::string text;
  for (const auto& info : infos) {
    if (!text.empty()) text += "; ";
    text += std::to_string(info.index) + ": " + info.name + " (" + info.type +
            (info.usable ? "" : ", unusable: needs Vulkan 1.1 and a compute queue") + ")";
  }
  return text;
}

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

// Index of the device to use, and why.
std::pair<int, std::string> pick(const std::vector<VulkanDeviceInfo>& infos,
                                 const std::vector<vk::PhysicalDeviceType>& types) {
  const char* forced = std::getenv("ARAPD_VK_DEVICE");
  if (forced != nullptr && *forced != '\0') {
    const std::string want = forced;
    const bool is_index =
        std::all_of(want.begin(), want.end(), [](unsigned char c) { return std::isdigit(c) != 0; });
    for (const auto& info : infos) {
      const bool match = is_index ? std::to_string(info.index) == want
                                  : lower(info.name).find(lower(want)) != std::string::npos;
      if (!match) continue;
      if (!info.usable) {
        throw std::runtime_error("vulkan: ARAPD_VK_DEVICE=" + want + " picks device " +
                                 list_text({info}));
      }
      return {info.index, "forced by ARAPD_VK_DEVICE=" + want};
    }
    throw std::runtime_error("vulkan: ARAPD_VK_DEVICE=" + want +
                             " matches no device index or name; devices: " + list_text(infos));
  }
  int best = -1;
  for (const auto& info : infos) {
    if (!info.usable) continue;
    if (best < 0 || type_rank(types[info.index]) < type_rank(types[best])) best = info.index;
  }
  if (best < 0) {
    throw std::runtime_error(
        "vulkan: no usable Vulkan device (looked for a device with Vulkan 1.1 and a compute "
        "queue; found: " +
        list_text(infos) + ")");
  }
  return {best, "best of " + std::to_string(infos.size()) +
                    " device(s) by type (discrete > integrated > virtual > cpu)"};
}

}  // namespace

std::vector<VulkanDeviceInfo> list_vulkan_devices() {
  try {
    vk::raii::Context context;
    const vk::raii::Instance instance = make_instance(context);
    return describe(vk::raii::PhysicalDevices(instance));
  } catch (const std::exception&) {
    return {};  // no loader, no ICD, or an ICD that fails: no devices, as documented
  }
}

VulkanContext::VulkanContext() {
  instance_ = make_instance(context_);
  vk::raii::PhysicalDevices devices(instance_);
  const std::vector<VulkanDeviceInfo> infos = describe(devices);
  std::vector<vk::PhysicalDeviceType> types;
  for (const auto& d : devices) types.push_back(d.getProperties().deviceType);
  const auto [index, reason] = pick(infos, types);
  physical_device_ = std::move(devices[index]);
  properties_ = physical_device_.getProperties();
  memory_properties_ = physical_device_.getMemoryProperties();
  info_ = infos[index];
  selection_reason_ = reason;
  queue_family_ = *compute_family(physical_device_);

  // VK_EXT_external_memory_host, where offered, lets a kernel read the caller's array in place
  // (VulkanContext::host_import_alignment).
  std::vector<const char*> extensions;
  for (const vk::ExtensionProperties& e : physical_device_.enumerateDeviceExtensionProperties()) {
    if (std::string(e.extensionName.data()) == VK_EXT_EXTERNAL_MEMORY_HOST_EXTENSION_NAME) {
      extensions.push_back(VK_EXT_EXTERNAL_MEMORY_HOST_EXTENSION_NAME);
      host_import_alignment_ =
          physical_device_
              .getProperties2<vk::PhysicalDeviceProperties2,
                              vk::PhysicalDeviceExternalMemoryHostPropertiesEXT>()
              .get<vk::PhysicalDeviceExternalMemoryHostPropertiesEXT>()
              .minImportedHostPointerAlignment;
    }
  }

  const float priority = 1.0f;
  const vk::DeviceQueueCreateInfo queue_info({}, queue_family_, 1, &priority);
  device_ =
      vk::raii::Device(physical_device_, vk::DeviceCreateInfo({}, queue_info, {}, extensions));
  queue_ = vk::raii::Queue(device_, queue_family_, 0);
  command_pool_ = vk::raii::CommandPool(
      device_,
      vk::CommandPoolCreateInfo(vk::CommandPoolCreateFlagBits::eResetCommandBuffer, queue_family_));
  vk::raii::CommandBuffers buffers(
      device_, vk::CommandBufferAllocateInfo(*command_pool_, vk::CommandBufferLevel::ePrimary, 1));
  command_buffer_ = std::move(buffers[0]);
  fence_ = vk::raii::Fence(device_, vk::FenceCreateInfo());
}

std::uint32_t VulkanContext::find_memory_type(std::uint32_t type_bits,
                                              vk::MemoryPropertyFlags required,
                                              vk::MemoryPropertyFlags preferred) const {
  std::optional<std::uint32_t> fallback;
  for (std::uint32_t t = 0; t < memory_properties_.memoryTypeCount; ++t) {
    if (!(type_bits & (1u << t))) continue;
    const auto flags = memory_properties_.memoryTypes[t].propertyFlags;
    if ((flags & required) != required) continue;
    if ((flags & preferred) == preferred) return t;
    if (!fallback) fallback = t;
  }
  if (!fallback) {
    throw std::runtime_error("vulkan: no memory type with flags " + vk::to_string(required) +
                             " on " + info_.name);
  }
  return *fallback;
}

void VulkanContext::submit_and_wait(
    const std::function<void(const vk::raii::CommandBuffer&)>& record) {
  command_buffer_.reset();
  command_buffer_.begin(vk::CommandBufferBeginInfo(vk::CommandBufferUsageFlagBits::eOneTimeSubmit));
  record(command_buffer_);
  command_buffer_.end();
  const vk::CommandBuffer cmd = *command_buffer_;
  queue_.submit(vk::SubmitInfo({}, {}, cmd), *fence_);
  const vk::Result waited = device_.waitForFences(*fence_, VK_TRUE, UINT64_MAX);
  device_.resetFences(*fence_);
  if (waited != vk::Result::eSuccess) {
    throw std::runtime_error("vulkan: waiting for the compute queue failed: " +
                             vk::to_string(waited));
  }
}

}  // namespace arapd::gpu
