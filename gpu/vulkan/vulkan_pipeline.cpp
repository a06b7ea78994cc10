#include "gpu/vulkan/vulkan_pipeline.h"

#include <map>
#include <vector>

namespace arapd::gpu {

ComputePipeline::ComputePipeline(const VulkanContext& context, const std::uint32_t* spirv,
                                 std::size_t words, std::vector<BindingLayout> layout,
                                 std::uint32_t push_constant_bytes)
    : context_(&context),
      layout_bindings_(std::move(layout)),
      push_constant_bytes_(push_constant_bytes) {
  const vk::raii::Device& device = context.device();
  module_ = vk::raii::ShaderModule(
      device, vk::ShaderModuleCreateInfo({}, words * sizeof(std::uint32_t), spirv));

  std::vector<vk::DescriptorSetLayoutBinding> bindings;
  std::map<vk::DescriptorType, std::uint32_t> per_type;
  for (std::uint32_t b = 0; b < layout_bindings_.size(); ++b) {
    const vk::DescriptorType type = layout_bindings_[b].type;
    if (type != vk::DescriptorType::eStorageBuffer &&
        type != vk::DescriptorType::eUniformTexelBuffer &&
        type != vk::DescriptorType::eStorageTexelBuffer) {
      throw std::logic_error("vulkan: binding " + std::to_string(b) +
                             " is neither a storage buffer nor a texel buffer");
    }
    bindings.emplace_back(b, type, 1, vk::ShaderStageFlagBits::eCompute);
    ++per_type[type];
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

  std::vector<vk::DescriptorPoolSize> pool_sizes;
  for (const auto& [type, count] : per_type) pool_sizes.emplace_back(type, count);
  if (pool_sizes.empty()) pool_sizes.emplace_back(vk::DescriptorType::eStorageBuffer, 1);
  descriptor_pool_ = vk::raii::DescriptorPool(
      device, vk::DescriptorPoolCreateInfo(vk::DescriptorPoolCreateFlagBits::eFreeDescriptorSet, 1,
                                           pool_sizes));
  vk::raii::DescriptorSets sets(device,
                                vk::DescriptorSetAllocateInfo(*descriptor_pool_, set_layout));
  set_ = std::move(sets[0]);
}

void ComputePipeline::bind(std::initializer_list<Binding> buffers) {
  if (buffers.size() != layout_bindings_.size()) {
    throw std::logic_error("vulkan: " + std::to_string(buffers.size()) +
                           " buffers bound to a pipeline with " +
                           std::to_string(layout_bindings_.size()));
  }
  // The old views may go now: the descriptors that name them are rewritten below and no
  // submitted work uses the set (see bind's contract).
  views_.clear();
  views_.reserve(buffers.size());
  std::vector<vk::DescriptorBufferInfo> infos(buffers.size());
  std::vector<vk::BufferView> view_handles(buffers.size());
  std::vector<vk::WriteDescriptorSet> writes;
  std::uint32_t i = 0;
  for (const Binding& b : buffers) {
    const BindingLayout& layout = layout_bindings_[i];
    if (layout.type == vk::DescriptorType::eStorageBuffer) {
      infos[i] = vk::DescriptorBufferInfo(*b.buffer->buffer, b.offset, b.bytes);
      writes.emplace_back(*set_, i, 0, 1, layout.type, nullptr, &infos[i]);
    } else {
      views_.emplace_back(
          context_->device(),
          vk::BufferViewCreateInfo({}, *b.buffer->buffer, layout.format, b.offset, b.bytes));
      view_handles[i] = *views_.back();
      writes.emplace_back(*set_, i, 0, 1, layout.type, nullptr, nullptr, &view_handles[i]);
    }
    ++i;
  }
  context_->device().updateDescriptorSets(writes, {});
}

}  // namespace arapd::gpu
