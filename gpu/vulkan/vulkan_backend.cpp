#include "gpu/vulkan/vulkan_backend.h"

#include <string>

#include "geometry/core/error.h"
#include "geometry/kernels/percentile_rank.h"
#include "gpu/argument_checks.h"
#include "gpu/vulkan/chamfer_op.h"
#include "gpu/vulkan/fit_rotations_op.h"
#include "gpu/vulkan/marching_cubes_op.h"
#include "gpu/vulkan/percentile_op.h"
#include "gpu/vulkan/vulkan_buffer.h"
#include "gpu/vulkan/vulkan_context.h"

namespace arapd::gpu {

struct VulkanBackend::Impl {
  explicit Impl(const VulkanBackendOptions& o) : options(o) {}

  VulkanBackendOptions options;
  VulkanContext context;
  BufferPool pool{context};
  PercentileOp percentile{context, pool, options};
  ChamferOp chamfer{context, pool, options};
  FitRotationsOp fit_rotations{context, pool, options};
  MarchingCubesOp marching_cubes{context, pool, options};
};

VulkanBackend::VulkanBackend(const VulkanBackendOptions& options)
    : impl_(std::make_unique<Impl>(options)) {}

VulkanBackend::~VulkanBackend() = default;

std::string VulkanBackend::device_name() const {
  return impl_->context.info().name + " (Vulkan, " + impl_->context.info().type + ")";
}

std::string VulkanBackend::selection_reason() const {
  return impl_->context.selection_reason();
}

std::int64_t VulkanBackend::device_allocations() const {
  return impl_->pool.allocations();
}

void VulkanBackend::percentile(const float* values, std::int64_t rows, std::int64_t cols, double p,
                               float* out) {
  check_percentile_args(rows, cols, p);
  if (rows <= 0) return;
  impl_->percentile.run(values, rows, cols, geometry::percentile_rank(p, cols), out);
}

void VulkanBackend::fit_rotations(const geometry::ShapeStackView& P,
                                  const geometry::ShapeStackView& Q,
                                  const std::vector<geometry::Index>& pairs,
                                  const geometry::Adjacency& adjacency,
                                  const geometry::FitRotationsOptions& options, float* maps,
                                  float* residuals) {
  check_fit_args(P, Q, pairs, adjacency, options);
  impl_->fit_rotations.run(P, Q, pairs, adjacency, options, maps, residuals);
}

std::vector<geometry::TriMesh> VulkanBackend::marching_cubes(
    const std::vector<geometry::ScalarGridView>& grids, float iso) {
  for (std::size_t s = 0; s < grids.size(); ++s) {
    try {
      check_mc_grid(grids[s], iso);  // samples: flagged by marching_cubes_signs.comp
    } catch (const geometry::InputError& e) {
      throw geometry::InputError("grid " + std::to_string(s) + ": " + e.what());
    }
  }
  return impl_->marching_cubes.run(grids, iso);
}

std::vector<geometry::ChamferHausdorff> VulkanBackend::chamfer_hausdorff(
    const geometry::ShapeStackView& A, const geometry::ShapeStackView& B,
    const std::vector<geometry::ShapePair>& pairs) {
  check_chamfer_pairs(A, B, pairs);
  return impl_->chamfer.distances(A, B, pairs);
}

geometry::RowMatrixXd VulkanBackend::chamfer_hausdorff(const geometry::ShapeStackView& A,
                                                       const geometry::ShapeStackView& B,
                                                       geometry::ChamferMeasure measure) {
  check_chamfer_all(A, B);
  return impl_->chamfer.matrix(A, B, measure);
}

}  // namespace arapd::gpu
