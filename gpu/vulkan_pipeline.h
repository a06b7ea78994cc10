#pragma once
// A compute op in the Kompute sense (STYLE.md): pipeline + storage-buffer bindings + one
// push-constant struct + dispatch size, recorded into a command buffer. Built once per backend
// from SPIR-V embedded at build time (cmake/arapd_shaders.cmake).

#include <array>
#include <cstdint>
#include <initializer_list>
#include <stdexcept>
#include <string>

#include <vulkan/vulkan_raii.hpp>

#include "gpu/vulkan_buffer.h"
#include "gpu/vulkan_context.h"

namespace arapd::gpu {

class ComputePipeline {
 public:
  // spirv: the shader's words; it must declare `num_buffers` storage buffers at set 0, bindings
  // 0 .. num_buffers - 1, and a push-constant block of `push_constant_bytes` (0 for none).
  ComputePipeline(const VulkanContext& context, const std::uint32_t* spirv, std::size_t words,
                  std::uint32_t num_buffers, std::uint32_t push_constant_bytes);

  template <std::size_t N>
  ComputePipeline(const VulkanContext& context, const std::array<std::uint32_t, N>& spirv,
                  std::uint32_t num_buffers, std::uint32_t push_constant_bytes)
      : ComputePipeline(context, spirv.data(), N, num_buffers, push_constant_bytes) {}

  // A storage-buffer binding: the first `bytes` of `buffer` (a pooled buffer may be larger than
  // what one call needs, and a binding must stay within maxStorageBufferRange).
  struct Binding {
    const VulkanBuffer* buffer;
    vk::DeviceSize bytes;
  };
  // Points binding i at buffers[i]. Call only while no submitted work uses the pipeline (the
  // backend waits after every submission).
  void bind(std::initializer_list<Binding> buffers);

  // Records bind + push constants + dispatch of groups_x workgroups.
  template <class Push>
  void record(const vk::raii::CommandBuffer& cmd, const Push& push, std::uint32_t groups_x) const {
    if (sizeof(Push) != push_constant_bytes_) {
      throw std::logic_error("vulkan: push-constant struct of " + std::to_string(sizeof(Push)) +
                             " bytes for a pipeline declared with " +
                             std::to_string(push_constant_bytes_));
    }
    cmd.bindPipeline(vk::PipelineBindPoint::eCompute, *pipeline_);
    cmd.bindDescriptorSets(vk::PipelineBindPoint::eCompute, *layout_, 0, *set_, {});
    cmd.pushConstants<Push>(*layout_, vk::ShaderStageFlagBits::eCompute, 0, push);
    cmd.dispatch(groups_x, 1, 1);
  }

 private:
  const VulkanContext* context_;
  std::uint32_t num_buffers_;
  std::uint32_t push_constant_bytes_;
  vk::raii::ShaderModule module_{nullptr};
  vk::raii::DescriptorSetLayout set_layout_{nullptr};
  vk::raii::PipelineLayout layout_{nullptr};
  vk::raii::Pipeline pipeline_{nullptr};
  vk::raii::DescriptorPool descriptor_pool_{nullptr};
  vk::raii::DescriptorSet set_{nullptr};
};

}  // namespace arapd::gpu
