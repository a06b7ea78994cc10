#pragma once
// The scan op of the vulkan backend: shaders/scan.comp, the exclusive uint prefix sums of the x
// and y of uvec4 records in place in a work buffer (reduce-then-scan: a reduce dispatch into
// per-workgroup sums, then the scan), as marching cubes uses it (gpu/vulkan/marching_cubes_op.h).

#include <cstdint>

#include <vulkan/vulkan_raii.hpp>

#include "gpu/vulkan/vulkan_backend_options.h"
#include "gpu/vulkan/vulkan_buffer.h"
#include "gpu/vulkan/vulkan_context.h"
#include "gpu/vulkan/vulkan_pipeline.h"

namespace arapd::gpu {

// Workgroups of a scan dispatch at most: each one of the second pass sums up to this many
// per-workgroup sums itself.
constexpr std::int64_t kScanMaxGroups = 4096;

class ScanOp {
 public:
  // Builds the pipeline. context and options must outlive the op.
  ScanOp(const VulkanContext& context, const VulkanBackendOptions& options);

  // Points the scan at the first `bytes` of `work`. Call only while no submitted work uses it.
  void bind(const VulkanBuffer& work, vk::DeviceSize bytes);
  // Records the scan of the n records from record `offset` of the work buffer, with the
  // per-workgroup sums in the kScanMaxGroups records from record `sums_offset` (reduce, scan),
  // a barrier after each dispatch. Workgroups per dispatch: see workgroups_per_copy
  // (gpu/vulkan/op_support.h) and VulkanBackendOptions::max_marching_cubes_groups_per_dispatch.
  void record(const vk::raii::CommandBuffer& cmd, std::int64_t n, std::int64_t offset,
              std::int64_t sums_offset) const;

 private:
  const VulkanContext& context_;
  const VulkanBackendOptions& options_;
  ComputePipeline pipeline_;  // scan.comp
};

}  // namespace arapd::gpu
