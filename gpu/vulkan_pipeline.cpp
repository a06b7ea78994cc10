#include "gpu/vulkan_pipeline.h"

#include <vector>

namespace arapd::gpu {

ComputePipeline::ComputePipeline(const VulkanContext& context, const std::uint32_t* spirv,
                                 std::size_t words, std::uint32_t num_buffers,
                                 std::uint32_t push_constant_bytes)
    : context_(&context), num_buffers_(num_buffers), push_constant_bytes_(push_constant_bytes) {
  const vk::raii::Device& device = context.device();
  module_ = vk::raii::ShaderModule(
      device, vk::ShaderModuleCreateInfo({}, words * sizeof(std::uint32_t), spirv));

  std::vector<vk::DescriptorSetLayoutBinding> bindings;
  for (std::uint32_t b = 0; b < num_buffers; ++b) {
    bindings.emplace_back(b, vk::DescriptorType::eStorageBuffer, 1,
                          vk::ShaderStageFlagBits::eCompute);
  }
  set_layout_ =
      vk::raii::DescriptorSetLayout(device, vk::DescriptorSetLayoutCreateInfo({}, bindings));
  const vk::PushConstantRange range(vk::ShaderStageFlagBits::eCompute, 0, push_constant_bytes);
  const vk::DescriptorSetLayout set_layout = *set_layout_;
  vk::PipelineLayoutCreateInfo layout_info({}, set_layout);
  if (push_constant_bytes > 0) layout_info.setPushConstantRanges(range);
  layout_ = vk::raii::PipelineLayout(device, layout_info);

  const vk::PipelineShaderStageCreateInfo stage({}, vk::ShaderStageFlagBits::eCompute, *module_,
                                                "main");
  pipeline_ =
      vk::raii::Pipeline(device, nullptr, vk::ComputePipelineCreateInfo({}, stage, *layout_));

  const vk::DescriptorPoolSize pool_size(vk::DescriptorType::eStorageBuffer,
                                         std::max<std::uint32_t>(1, num_buffers));
  descriptor_pool_ = vk::raii::DescriptorPool(
      device, vk::DescriptorPoolCreateInfo(vk::DescriptorPoolCreateFlagBits::eFreeDescriptorSet, 1,
                                           pool_size));
  vk::raii::DescriptorSets sets(device,
                                vk::DescriptorSetAllocateInfo(*descriptor_pool_, set_layout));
  set_ = std::move(sets[0]);
}

void ComputePipeline::bind(std::initializer_list<Binding> buffers) {
  if (buffers.size() != num_buffers_) {
    throw std::logic_error("vulkan: " + std::to_string(buffers.size()) +
                           " buffers bound to a pipeline with " + std::to_string(num_buffers_));
  }
  std::vector<vk::DescriptorBufferInfo> infos;
  for (const Binding& b : buffers) infos.emplace_back(*b.buffer->buffer, 0, b.bytes);
  std::vector<vk::WriteDescriptorSet> writes;
  for (std::uint32_t i = 0; i < infos.size(); ++i) {
    writes.emplace_back(*set_, i, 0, 1, vk::DescriptorType::eStorageBuffer, nullptr, &infos[i]);
  }
  context_->device().updateDescriptorSets(writes, {});
}

}  // namespace arapd::gpu
