#pragma once
// The chamfer_hausdorff op of the vulkan backend: per query point the float32 minimum squared
// distance to the target set, by brute force (shaders/chamfer_hausdorff.comp) or by uniform grids
// built on the host (shaders/chamfer_grid.comp, gpu/point_grid.h; VulkanBackendOptions::
// chamfer_method), reduced on the host in double to the Chamfer/Hausdorff measures of
// geometry/kernels/chamfer_hausdorff.h: within a relative ~1e-6 of each distance of the cpu
// backend (float32 rounding of the squared distance and near-ties between candidates).

#include <vector>

#include "geometry/core/types.h"
#include "geometry/kernels/chamfer_hausdorff.h"
#include "gpu/vulkan/vulkan_backend_options.h"
#include "gpu/vulkan/vulkan_buffer.h"
#include "gpu/vulkan/vulkan_context.h"
#include "gpu/vulkan/vulkan_pipeline.h"

namespace arapd::gpu {

class ChamferOp {
 public:
  // Builds both pipelines. context, pool and options must outlive the op.
  ChamferOp(VulkanContext& context, BufferPool& pool, const VulkanBackendOptions& options);

  // Both directions of every pair: shape pairs[k].a of A against shape pairs[k].b of B. The
  // arguments are checked by the caller (check_chamfer_pairs in gpu/argument_checks.h).
  std::vector<geometry::ChamferHausdorff> distances(const geometry::ShapeStackView& A,
                                                    const geometry::ShapeStackView& B,
                                                    const std::vector<geometry::ShapePair>& pairs);
  // The S_a by S_b matrix of `measure`; for one collection against itself only a < b is
  // computed (symmetric, zero diagonal). Arguments checked by the caller (check_chamfer_all).
  geometry::RowMatrixXd matrix(const geometry::ShapeStackView& A, const geometry::ShapeStackView& B,
                               geometry::ChamferMeasure measure);

 private:
  VulkanContext& context_;
  BufferPool& pool_;
  const VulkanBackendOptions& options_;
  ComputePipeline brute_force_;  // chamfer_hausdorff.comp
  ComputePipeline grid_;         // chamfer_grid.comp
};

}  // namespace arapd::gpu
