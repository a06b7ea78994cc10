#pragma once
// The vulkan backend: kernels as compute shaders (shaders/*.comp, embedded SPIR-V) over the
// runtime in vulkan_context.h / vulkan_buffer.h / vulkan_pipeline.h. This header is free of
// Vulkan types so callers need not see the Vulkan headers; it exists only in builds with
// ARAPD_WITH_VULKAN (make_backend is the usual way in).
//
// One op per kernel family, each in its own file with its push-constant struct, pipelines and
// buffers: gpu/vulkan/percentile_op.h (bit-exact with the cpu backend), chamfer_op.h (within a
// relative ~1e-6 of each distance), fit_rotations_op.h (within 2e-5 l_i in residual, 1e-4 in
// rigid/similarity map entries) and marching_cubes_op.h (F identical, V within 1e-5 spacing);
// this class checks the arguments (gpu/argument_checks.h) and forwards to them.

#include <cstdint>
#include <memory>

#include "gpu/backend.h"
#include "gpu/vulkan/vulkan_backend_options.h"

namespace arapd::gpu {

class VulkanBackend final : public Backend {
 public:
  // Picks the device (vulkan_context.h) and builds every pipeline once. Throws
  // std::runtime_error when no usable device exists.
  explicit VulkanBackend(const VulkanBackendOptions& options = {});
  ~VulkanBackend() override;

  std::string name() const override { return "vulkan"; }
  std::string device_name() const override;
  std::int64_t device_allocations() const override;

  void percentile(const float* values, std::int64_t rows, std::int64_t cols, double p,
                  float* out) override;
  void fit_rotations(const geometry::ShapeStackView& P, const geometry::ShapeStackView& Q,
                     const std::vector<geometry::Index>& pairs,
                     const geometry::Adjacency& adjacency,
                     const geometry::FitRotationsOptions& options, float* maps,
                     float* residuals) override;
  std::vector<geometry::TriMesh> marching_cubes(const std::vector<geometry::ScalarGridView>& grids,
                                                float iso) override;
  std::vector<geometry::ChamferHausdorff> chamfer_hausdorff(
      const geometry::ShapeStackView& A, const geometry::ShapeStackView& B,
      const std::vector<geometry::ShapePair>& pairs) override;
  geometry::RowMatrixXd chamfer_hausdorff(const geometry::ShapeStackView& A,
                                          const geometry::ShapeStackView& B,
                                          geometry::ChamferMeasure measure) override;

  // Why this device was picked (ARAPD_VK_DEVICE or the type ranking).
  std::string selection_reason() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace arapd::gpu
