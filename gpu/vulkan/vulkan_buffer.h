#pragma once
// Vulkan buffers of the vulkan backend and a small pool that lets repeated kernel calls of the
// same sizes reuse their buffers instead of reallocating device memory.
//
// Data path (general, also right where device memory is not host-visible): kernels read and
// write kDevice buffers; inputs are written into a kUpload staging buffer and copied to the
// device, results are copied into a kReadback staging buffer and read there. Where the kUpload
// memory is device-local as well (lavapipe and other unified-memory devices, resizable BAR), a
// kernel may bind the kUpload buffer itself and skip the copy (VulkanBuffer::device_local), and
// likewise write a device-local kReadback buffer.

#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include <vulkan/vulkan_raii.hpp>

#include "gpu/vulkan/vulkan_context.h"

namespace arapd::gpu {

enum class MemoryKind {
  kDevice,    // device-local where available; storage or texel buffer, transfer source and dst
  kUpload,    // host-visible, coherent, persistently mapped; transfer source, storage/texel buffer
  kReadback,  // host-visible, coherent (cached where available), mapped; transfer dst, storage
};

// One buffer with its own memory (one move-only owner each).
struct VulkanBuffer {
  vk::raii::Buffer buffer{nullptr};
  vk::raii::DeviceMemory memory{nullptr};
  vk::DeviceSize size = 0;    // bytes
  void* mapped = nullptr;     // host address for kUpload / kReadback, null for kDevice
  bool device_local = false;  // its memory type is device-local (kUpload: bind it directly)
};

// Allocates a buffer of `bytes` (> 0) of `kind`.
VulkanBuffer make_buffer(const VulkanContext& context, vk::DeviceSize bytes, MemoryKind kind);

// A kernel input read from the caller's memory in place (VK_EXT_external_memory_host): a buffer
// over the whole import-aligned pages that hold [data, data + bytes), which start `offset` bytes
// before data. Made only where the context offers the extension and the imported memory is
// device-local (lavapipe: the kernel then reads the caller's array with no copy at all), else
// nullopt, and the caller stages the data as usual. Usable as a storage or uniform texel buffer,
// read only; the memory must stay valid and unchanged while submitted work reads it.
struct HostImport {
  VulkanBuffer buffer;  // mapped = null (the caller has the address)
  vk::DeviceSize offset = 0;
};
std::optional<HostImport> import_host_memory(const VulkanContext& context, const void* data,
                                             vk::DeviceSize bytes);

// Hands out buffers of a kind and at least a size; a released buffer is kept for the next
// request it fits (at most kMaxFree idle buffers are kept; beyond that the oldest idle one is
// freed). Not thread-safe. The pool must outlive its leases.
class BufferPool {
  struct Entry {
    VulkanBuffer buffer;
    MemoryKind kind;
    bool in_use = false;
  };

 public:
  static constexpr std::size_t kMaxFree = 8;

  // A buffer on loan; returned to the pool when the lease is destroyed.
  class Lease {
   public:
    Lease() = default;
    Lease(Lease&& other) noexcept : entry_(other.entry_) { other.entry_ = nullptr; }
    Lease& operator=(Lease&& other) noexcept;
    Lease(const Lease&) = delete;
    Lease& operator=(const Lease&) = delete;
    ~Lease();
    VulkanBuffer& operator*() const { return entry_->buffer; }
    VulkanBuffer* operator->() const { return &entry_->buffer; }

   private:
    friend class BufferPool;
    explicit Lease(Entry* entry) : entry_(entry) {}
    Entry* entry_ = nullptr;
  };

  explicit BufferPool(const VulkanContext& context) : context_(&context) {}

  // The smallest idle buffer of `kind` with size >= bytes, else a new one of exactly `bytes`.
  Lease acquire(vk::DeviceSize bytes, MemoryKind kind);
  // Buffers allocated so far (what tests watch to prove reuse).
  std::int64_t allocations() const { return allocations_; }

 private:
  const VulkanContext* context_;
  std::vector<std::unique_ptr<Entry>> entries_;  // stable addresses for leases
  std::int64_t allocations_ = 0;
};

}  // namespace arapd::gpu
