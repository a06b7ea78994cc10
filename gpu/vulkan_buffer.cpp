#include "gpu/vulkan_buffer.h"

#include <algorithm>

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
