#include "gpu/make_backend.h"

#include <cstdlib>
#include <stdexcept>
#include <string>
#include <vector>

#include "gpu/cpu/cpu_backend.h"
#include "gpu/list_cuda_devices.h"
#include "gpu/list_vulkan_devices.h"
#if ARAPD_WITH_VULKAN
#include "gpu/vulkan/vulkan_backend.h"
#endif
#if ARAPD_WITH_CUDA
#include "gpu/cuda/cuda_backend.h"
#endif

namespace arapd::gpu {

namespace {

std::unique_ptr<Backend> make_cpu(const std::string& why) {
  auto backend = std::make_unique<CpuBackend>();
  backend->set_selection_message(why + ": cpu backend on " + backend->device_name());
  return backend;
}

std::unique_ptr<Backend> make_vulkan(const std::string& why) {
#if ARAPD_WITH_VULKAN
  auto backend = std::make_unique<VulkanBackend>();
  backend->set_selection_message(why + ": vulkan backend on " + backend->device_name() + ", " +
                                 backend->selection_reason());
  return backend;
#else
  throw std::runtime_error(
      "vulkan backend: this build of arapd has no Vulkan (ARAPD_WITH_VULKAN was OFF at configure "
      "time: the Vulkan loader/headers or glslangValidator were not found)");
#endif
}

std::unique_ptr<Backend> make_cuda(const std::string& why) {
#if ARAPD_WITH_CUDA
  auto backend = std::make_unique<CudaBackend>();
  backend->set_selection_message(why + ": cuda backend on " + backend->device_name());
  return backend;
#else
  throw std::runtime_error(
      "cuda backend: no usable CUDA device (this build has no CUDA (ARAPD_WITH_CUDA=OFF): nvcc "
      "was not found at configure time)");
#endif
}

}  // namespace

std::unique_ptr<Backend> make_backend(BackendKind kind) {
  switch (kind) {
    case BackendKind::kCpu:
      return make_cpu("asked for cpu");
    case BackendKind::kVulkan:
      return make_vulkan("asked for vulkan");
    case BackendKind::kCuda:
      return make_cuda("asked for cuda");
    case BackendKind::kAuto: {
#if ARAPD_WITH_VULKAN
      const char* forced = std::getenv("ARAPD_VK_DEVICE");
      if (forced != nullptr && *forced != '\0') {
        return make_vulkan(std::string("auto with ARAPD_VK_DEVICE=") + forced);
      }
#endif
      // A CUDA device first: its backend runs every kernel natively. One that cannot run this
      // build's kernels (architecture not compiled) falls through to the choices below.
      std::string cuda_note;
#if ARAPD_WITH_CUDA
      if (!list_cuda_devices().empty()) {
        try {
          return make_cuda("auto found a CUDA device");
        } catch (const std::runtime_error& e) {
          cuda_note = std::string(" (CUDA skipped: ") + e.what() + ")";
        }
      }
#endif
#if ARAPD_WITH_VULKAN
      const std::vector<VulkanDeviceInfo> devices = list_vulkan_devices();
      std::string seen;
      for (const auto& d : devices) {
        if (d.usable && (d.type == "discrete" || d.type == "integrated")) {
          return make_vulkan("auto found a " + d.type + " GPU" + cuda_note);
        }
        seen += (seen.empty() ? "" : ", ") + d.name + " (" + d.type + ")";
      }
      return make_cpu((devices.empty()
                           ? std::string("auto found no CUDA or Vulkan device")
                           : "auto found no CUDA device and no discrete or integrated GPU (only " +
                                 seen +
                                 "; a CPU Vulkan device such as lavapipe is no faster than the "
                                 "cpu backend)") +
                      cuda_note);
#else
      return make_cpu("auto found no CUDA device, in a build without Vulkan" + cuda_note);
#endif
    }
  }
  throw std::invalid_argument("make_backend: invalid BackendKind");
}

}  // namespace arapd::gpu
