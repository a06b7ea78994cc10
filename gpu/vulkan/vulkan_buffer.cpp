#include "gpu/vulkan/vulkan_buffer.h"

#include <algorithm>
#include <cstdint>

namespace arapd::gpu {

VulkanBuffer make_buffer(const VulkanContext& context, vk::DeviceSize bytes, MemoryKind kind) {
  using Usage = vk::BufferUsageFlagBits;
  using Mem = vk::MemoryPropertyFlagBits;
  // Kernel inputs may be storage buffers or texel buffers (ComputePipeline::Binding).
  const vk::BufferUsageFlags kernel_input =
      Usage::eStorageBuffer | Usage::eUniformTexelBuffer | Usage::eStorageTexelBuffer;
  vk::BufferUsageFlags usage;
  vk::MemoryPropertyFlags required, preferred;
  switch (kind) {
    case MemoryKind::kDevice:
      usage = kernel_input | Usage::eTransferSrc | Usage::eTransferDst;
      preferred = Mem::eDeviceLocal;
      break;
    case MemoryKind::kUpload:
      usage = Usage::eTransferSrc | kernel_input;
      required = Mem::eHostVisible | Mem::eHostCoherent;
      break;
    case MemoryKind::kReadback:
      // A kernel may write a device-local readback buffer directly (VulkanBuffer::device_local).
      usage = Usage::eTransferDst | Usage::eStorageBuffer;
      required = Mem::eHostVisible | Mem::eHostCoherent;
      preferred = Mem::eHostVisible | Mem::eHostCoherent | Mem::eHostCached;
      break;
  }
  VulkanBuffer out;
  out.size = bytes;
  out.buffer = vk::raii::Buffer(
      context.device(), vk::BufferCreateInfo({}, bytes, usage, vk::SharingMode::eExclusive));
  const vk::MemoryRequirements req = out.buffer.getMemoryRequirements();
  const std::uint32_t type = context.find_memory_type(req.memoryTypeBits, required, preferred);
  out.device_local = static_cast<bool>(context.memory_type_flags(type) & Mem::eDeviceLocal);
  out.memory = vk::raii::DeviceMemory(context.device(), vk::MemoryAllocateInfo(req.size, type));
  out.buffer.bindMemory(*out.memory, 0);
  if (kind != MemoryKind::kDevice) out.mapped = out.memory.mapMemory(0, bytes);
  return out;
}

std::optional<HostImport> import_host_memory(const VulkanContext& context, const void* data,
                                             vk::DeviceSize bytes) {
  const vk::DeviceSize align = context.host_import_alignment();
  if (align == 0 || data == nullptr || bytes == 0) return std::nullopt;
  constexpr auto kHandle = vk::ExternalMemoryHandleTypeFlagBits::eHostAllocationEXT;
  const auto address = reinterpret_cast<std::uintptr_t>(data);
  const std::uintptr_t start = address / align * align;
  HostImport out;
  out.offset = address - start;
  const vk::DeviceSize size = (out.offset + bytes + align - 1) / align * align;
  // The import takes a non-const pointer; the buffer is only ever read (a kernel input).
  void* host = reinterpret_cast<void*>(start);
  try {
    const std::uint32_t host_types =
        context.device().getMemoryHostPointerPropertiesEXT(kHandle, host).memoryTypeBits;
    const vk::StructureChain<vk::BufferCreateInfo, vk::ExternalMemoryBufferCreateInfo> info(
        vk::BufferCreateInfo(
            {}, size,
            vk::BufferUsageFlagBits::eStorageBuffer | vk::BufferUsageFlagBits::eUniformTexelBuffer,
            vk::SharingMode::eExclusive),
        vk::ExternalMemoryBufferCreateInfo(kHandle));
    out.buffer.buffer = vk::raii::Buffer(context.device(), info.get<vk::BufferCreateInfo>());
    out.buffer.size = size;
    const vk::MemoryRequirements req = out.buffer.buffer.getMemoryRequirements();
    if (req.size > size || size % req.alignment != 0) return std::nullopt;
    const std::uint32_t types = req.memoryTypeBits & host_types;
    std::optional<std::uint32_t> type;
    for (std::uint32_t t = 0; t < 32 && !type; ++t) {
      if ((types & (1u << t)) &&
          (context.memory_type_flags(t) & vk::MemoryPropertyFlagBits::eDeviceLocal)) {
        type = t;
      }
    }
    if (!type) return std::nullopt;  // a discrete GPU: staging and a device copy read faster
    const vk::StructureChain<vk::MemoryAllocateInfo, vk::ImportMemoryHostPointerInfoEXT> alloc(
        vk::MemoryAllocateInfo(size, *type), vk::ImportMemoryHostPointerInfoEXT(kHandle, host));
    out.buffer.memory =
        vk::raii::DeviceMemory(context.device(), alloc.get<vk::MemoryAllocateInfo>());
    out.buffer.buffer.bindMemory(*out.buffer.memory, 0);
    out.buffer.device_local = true;
  } catch (const vk::SystemError&) {
    return std::nullopt;  // memory the driver cannot import: stage it instead
  }
  return out;
}

BufferPool::Lease& BufferPool::Lease::operator=(Lease&& other) noexcept {
  if (this != &other) {
    if (entry_ != nullptr) entry_->in_use = false;
    entry_ = other.entry_;
    other.entry_ = nullptr;
  }
  return *this;
}

BufferPool::Lease::~Lease() {
  if (entry_ != nullptr) entry_->in_use = false;
}

BufferPool::Lease BufferPool::acquire(vk::DeviceSize bytes, MemoryKind kind) {
  Entry* best = nullptr;
  for (const auto& e : entries_) {
    if (e->in_use || e->kind != kind || e->buffer.size < bytes) continue;
    if (best == nullptr || e->buffer.size < best->buffer.size) best = e.get();
  }
  if (best == nullptr) {
    // Make room first: drop the oldest idle buffers beyond kMaxFree - 1.
    std::size_t idle = 0;
    for (const auto& e : entries_) idle += e->in_use ? 0 : 1;
    for (auto it = entries_.begin(); idle >= kMaxFree && it != entries_.end();) {
      if (!(*it)->in_use) {
        it = entries_.erase(it);
        --idle;
      } else {
        ++it;
      }
    }
    auto entry = std::make_unique<Entry>();
    entry->buffer = make_buffer(*context_, bytes, kind);
    entry->kind = kind;
    ++allocations_;
    best = entry.get();
    entries_.push_back(std::move(entry));
  }
  best->in_use = true;
  return Lease(best);
}

}  // namespace arapd::gpu
