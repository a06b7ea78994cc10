#include "gpu/vulkan/op_support.h"

#include <algorithm>
#include <thread>

namespace arapd::gpu {

void memory_barrier(const vk::raii::CommandBuffer& cmd, vk::PipelineStageFlags src_stage,
                    vk::AccessFlags src, vk::PipelineStageFlags dst_stage, vk::AccessFlags dst) {
  const vk::MemoryBarrier barrier(src, dst);
  cmd.pipelineBarrier(src_stage, dst_stage, {}, barrier, {}, {});
}

void compute_barrier(const vk::raii::CommandBuffer& cmd) {
  memory_barrier(cmd, vk::PipelineStageFlagBits::eComputeShader, vk::AccessFlagBits::eShaderWrite,
                 vk::PipelineStageFlagBits::eComputeShader,
                 vk::AccessFlagBits::eShaderRead | vk::AccessFlagBits::eShaderWrite);
}

void results_to_host(const vk::raii::CommandBuffer& cmd, const std::vector<ResultCopy>& copies) {
  if (copies.empty()) {
    memory_barrier(cmd, vk::PipelineStageFlagBits::eComputeShader, vk::AccessFlagBits::eShaderWrite,
                   vk::PipelineStageFlagBits::eHost, vk::AccessFlagBits::eHostRead);
    return;
  }
  memory_barrier(cmd, vk::PipelineStageFlagBits::eComputeShader, vk::AccessFlagBits::eShaderWrite,
                 vk::PipelineStageFlagBits::eTransfer, vk::AccessFlagBits::eTransferRead);
  for (const ResultCopy& c : copies) cmd.copyBuffer(c.src, c.dst, c.regions);
  memory_barrier(cmd, vk::PipelineStageFlagBits::eTransfer, vk::AccessFlagBits::eTransferWrite,
                 vk::PipelineStageFlagBits::eHost, vk::AccessFlagBits::eHostRead);
}

std::int64_t texel_limit(const VulkanContext& context, std::int64_t option) {
  std::int64_t t = std::min<std::int64_t>(context.limits().maxTexelBufferElements, 0x7fffffff);
  return option > 0 ? std::min(t, option) : t;
}

std::int64_t workgroups_per_copy(const VulkanContext& context, std::int64_t wanted,
                                 std::int64_t copies, std::int64_t max_per_copy) {
  std::int64_t total = context.limits().maxComputeWorkGroupCount[0];
  if (context.info().type == "cpu") {
    total = std::min<std::int64_t>(
        total, 4 * std::max<std::int64_t>(1, std::thread::hardware_concurrency()));
  }
  std::int64_t groups = std::min(wanted, total / copies);
  if (max_per_copy > 0) groups = std::min(groups, max_per_copy);
  return std::max<std::int64_t>(1, groups);
}

}  // namespace arapd::gpu
