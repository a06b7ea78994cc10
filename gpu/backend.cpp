#include "gpu/backend.h"

#include <stdexcept>

namespace arapd::gpu {

BackendKind parse_backend_kind(const std::string& name) {
  if (name == "cpu") return BackendKind::kCpu;
  if (name == "vulkan") return BackendKind::kVulkan;
  if (name == "cuda") return BackendKind::kCuda;
  if (name == "auto") return BackendKind::kAuto;
  throw std::invalid_argument("unknown GPU backend '" + name +
                              "', expected cpu, vulkan, cuda or auto");
}

const char* backend_kind_name(BackendKind kind) {
  switch (kind) {
    case BackendKind::kCpu:
      return "cpu";
    case BackendKind::kVulkan:
      return "vulkan";
    case BackendKind::kCuda:
      return "cuda";
    case BackendKind::kAuto:
      return "auto";
  }
  return "?";
}

}  // namespace arapd::gpu
