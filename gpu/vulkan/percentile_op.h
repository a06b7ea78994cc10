#pragma once
// The percentile op of the vulkan backend: shaders/percentile.comp selects each row's k-th value
// in a window bracketed by a sample of the row, in one read of the row; rows whose window missed
// the rank go to shaders/percentile_fallback.comp, the exact radix select, in a second
// submission. Bit-exact with the cpu backend (geometry/kernels/percentile.h).

#include <cstdint>

#include "gpu/vulkan/vulkan_backend_options.h"
#include "gpu/vulkan/vulkan_buffer.h"
#include "gpu/vulkan/vulkan_context.h"
#include "gpu/vulkan/vulkan_pipeline.h"

namespace arapd::gpu {

class PercentileOp {
 public:
  // Builds both pipelines. Throws std::runtime_error where the device cannot run their
  // workgroups. context, pool and options must outlive the op.
  PercentileOp(VulkanContext& context, BufferPool& pool, const VulkanBackendOptions& options);

  // out[r] = the k-th smallest (1-based) value of row r of values (rows by cols float32,
  // row-major) in the order of geometry/kernels/percentile.h. rows >= 1, 1 <= k <= cols: the
  // caller checks the arguments (gpu/argument_checks.h) and computes k
  // (geometry/kernels/percentile_rank.h). Throws InputError where a row exceeds what one binding
  // takes on the device.
  void run(const float* values, std::int64_t rows, std::int64_t cols, std::int64_t k, float* out);

 private:
  VulkanContext& context_;
  BufferPool& pool_;
  const VulkanBackendOptions& options_;
  ComputePipeline select_;    // percentile.comp
  ComputePipeline fallback_;  // percentile_fallback.comp
};

}  // namespace arapd::gpu
