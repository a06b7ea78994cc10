#pragma once
// The fit_rotations op of the vulkan backend: shaders/fit_rotations.comp, one invocation per
// (pair, vertex), ring sums and the svd3x3.cpp algorithm in float32 (its Jacobi rotation
// normalized by inversesqrt, see the shader), rigid / similarity / affine. Within 2e-5 l_i of the
// cpu backend in residual and 1e-4 in rigid/similarity map entries
// (geometry/kernels/fit_rotations.h).

#include <vector>

#include "geometry/core/types.h"
#include "geometry/kernels/fit_rotations.h"
#include "geometry/mesh/adjacency.h"
#include "gpu/vulkan/vulkan_backend_options.h"
#include "gpu/vulkan/vulkan_buffer.h"
#include "gpu/vulkan/vulkan_context.h"
#include "gpu/vulkan/vulkan_pipeline.h"

namespace arapd::gpu {

class FitRotationsOp {
 public:
  // Builds the pipeline. context, pool and options must outlive the op.
  FitRotationsOp(VulkanContext& context, BufferPool& pool, const VulkanBackendOptions& options);

  // geometry::fit_rotations on the device; the arguments are checked by the caller
  // (check_fit_args in gpu/argument_checks.h).
  void run(const geometry::ShapeStackView& P, const geometry::ShapeStackView& Q,
           const std::vector<geometry::Index>& pairs, const geometry::Adjacency& adjacency,
           const geometry::FitRotationsOptions& options, float* maps, float* residuals);

 private:
  VulkanContext& context_;
  BufferPool& pool_;
  const VulkanBackendOptions& options_;
  ComputePipeline pipeline_;  // fit_rotations.comp
};

}  // namespace arapd::gpu
