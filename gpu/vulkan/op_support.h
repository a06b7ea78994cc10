#pragma once
// What the ops of the vulkan backend (gpu/vulkan/*_op.h) share: the barriers between their
// passes, making their results visible to the host, and the device limits that size their
// dispatches.

#include <cstdint>
#include <vector>

#include <vulkan/vulkan_raii.hpp>

#include "gpu/vulkan/vulkan_context.h"

namespace arapd::gpu {

// Rows per submission are also capped by bytes, so a huge input does not ask for a staging and a
// device buffer of maxStorageBufferRange each (up to 4 GiB on desktop GPUs).
constexpr std::int64_t kMaxChunkBytes = std::int64_t{256} << 20;

// Transfer writes -> shader reads, or shader writes -> transfer reads, on the whole device.
void memory_barrier(const vk::raii::CommandBuffer& cmd, vk::PipelineStageFlags src_stage,
                    vk::AccessFlags src, vk::PipelineStageFlags dst_stage, vk::AccessFlags dst);

// Shader writes -> shader reads and writes of the next pass (the scan rewrites its input).
void compute_barrier(const vk::raii::CommandBuffer& cmd);

// A copy of kernel results into host-visible memory: one copyBuffer of `regions`.
struct ResultCopy {
  vk::Buffer src;
  vk::Buffer dst;
  std::vector<vk::BufferCopy> regions;
};

// Makes what the shaders recorded before wrote visible to the host: one barrier where they
// wrote the host-visible memory themselves (no copies: device-local readback memory, as on
// lavapipe), else the copies between a shader -> transfer and a transfer -> host barrier.
void results_to_host(const vk::raii::CommandBuffer& cmd, const std::vector<ResultCopy>& copies);

// Texels a texel view may hold: maxTexelBufferElements, at most 2^31 - 1 (texel indices are
// int in the shaders), at most `option` where that test option is set (> 0).
std::int64_t texel_limit(const VulkanContext& context, std::int64_t option = 0);

// Workgroups per copy for `wanted` (>= 1) per copy of `copies` (e.g. one per grid) of a kernel
// whose invocations stride over the rest: in all at most maxComputeWorkGroupCount[0], and on a
// CPU-type device (lavapipe: a few microseconds of thread-pool overhead per workgroup) about
// four per hardware thread; per copy at most `max_per_copy` where that test option is set (> 0);
// at least 1.
std::int64_t workgroups_per_copy(const VulkanContext& context, std::int64_t wanted,
                                 std::int64_t copies, std::int64_t max_per_copy);

}  // namespace arapd::gpu
