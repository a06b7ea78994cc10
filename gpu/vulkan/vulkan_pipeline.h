#pragma once
// A compute op in the Kompute sense (STYLE.md): pipeline + buffer bindings + one push-constant
// struct + dispatch size, recorded into a command buffer. Built once per backend from SPIR-V
// embedded at build time (cmake/arapd_shaders.cmake). A binding is a storage buffer (the
// default) or a texel buffer read through a vk::raii::BufferView of a fixed format.

#include <array>
#include <cstdint>
#include <initializer_list>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <vulkan/vulkan_raii.hpp>

#include "gpu/vulkan/vulkan_buffer.h"
#include "gpu/vulkan/vulkan_context.h"

namespace arapd::gpu {

// What the shader declares at one binding.
struct BindingLayout {
  // eStorageBuffer (a `buffer` block), eUniformTexelBuffer (samplerBuffer, texelFetch) or
  // eStorageTexelBuffer (imageBuffer, imageLoad / imageStore).
  vk::DescriptorType type = vk::DescriptorType::eStorageBuffer;
  // Texel format of a texel buffer (its view's); ignored for storage buffers.
  vk::Format format = vk::Format::eUndefined;
};

class ComputePipeline {
 public:
  // spirv: the shader's words; it must declare one binding per entry of `layout` at set 0,
  // bindings 0 .. layout.size() - 1, and a push-constant block of `push_constant_bytes` (0 for
  // none).
  ComputePipeline(const VulkanContext& context, const std::uint32_t* spirv, std::size_t words,
                  std::vector<BindingLayout> layout, std::uint32_t push_constant_bytes);
  // `num_buffers` storage buffers.
  ComputePipeline(const VulkanContext& context, const std::uint32_t* spirv, std::size_t words,
                  std::uint32_t num_buffers, std::uint32_t push_constant_bytes)
      : ComputePipeline(context, spirv, words, std::vector<BindingLayout>(num_buffers),
                        push_constant_bytes) {}

  template <std::size_t N>
  ComputePipeline(const VulkanContext& context, const std::array<std::uint32_t, N>& spirv,
                  std::uint32_t num_buffers, std::uint32_t push_constant_bytes)
      : ComputePipeline(context, spirv.data(), N, num_buffers, push_constant_bytes) {}
  template <std::size_t N>
  ComputePipeline(const VulkanContext& context, const std::array<std::uint32_t, N>& spirv,
                  std::vector<BindingLayout> layout, std::uint32_t push_constant_bytes)
      : ComputePipeline(context, spirv.data(), N, std::move(layout), push_constant_bytes) {}

  // A binding: `bytes` of `buffer` from `offset` (a pooled buffer may be larger than what one
  // call needs, and a binding must stay within maxStorageBufferRange, or for a texel buffer
  // within maxTexelBufferElements texels). offset must be a multiple of
  // minStorageBufferOffsetAlignment (storage buffers) or minTexelBufferOffsetAlignment (texel
  // buffers), and a texel buffer's buffer needs the matching usage (gpu/vulkan/vulkan_buffer.cpp).
  struct Binding {
    const VulkanBuffer* buffer;
    vk::DeviceSize bytes;
    vk::DeviceSize offset = 0;
  };
  // Points binding i at buffers[i] (a texel binding through a new view). Call only while no
  // submitted work uses the pipeline (the backend waits after every submission).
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
  std::vector<BindingLayout> layout_bindings_;
  std::uint32_t push_constant_bytes_;
  vk::raii::ShaderModule module_{nullptr};
  vk::raii::DescriptorSetLayout set_layout_{nullptr};
  vk::raii::PipelineLayout layout_{nullptr};
  vk::raii::Pipeline pipeline_{nullptr};
  vk::raii::DescriptorPool descriptor_pool_{nullptr};
  vk::raii::DescriptorSet set_{nullptr};
  std::vector<vk::raii::BufferView> views_;  // of the texel bindings, as last bound
};

}  // namespace arapd::gpu
