#pragma once
// The cpu backend: every kernel forwards to its reference implementation in geometry/ (OpenMP
// across the host's threads). It is the reference the other backends are tested against.

#include "gpu/backend.h"

namespace arapd::gpu {

class CpuBackend final : public Backend {
 public:
  std::string name() const override { return "cpu"; }
  std::string device_name() const override;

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
};

}  // namespace arapd::gpu
