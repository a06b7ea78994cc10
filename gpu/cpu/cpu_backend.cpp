#include "gpu/cpu/cpu_backend.h"

#include <thread>

#include "geometry/core/simd_level.h"
#include "geometry/kernels/marching_cubes.h"
#include "geometry/kernels/percentile.h"

namespace arapd::gpu {

std::string CpuBackend::device_name() const {
  return "host CPU: " + geometry::cpu_and_simd_description() + "; " +
         std::to_string(std::thread::hardware_concurrency()) + " hardware threads";
}

void CpuBackend::percentile(const float* values, std::int64_t rows, std::int64_t cols, double p,
                            float* out) {
  geometry::percentile(values, rows, cols, p, out);
}

void CpuBackend::fit_rotations(const geometry::ShapeStackView& P, const geometry::ShapeStackView& Q,
                               const std::vector<geometry::Index>& pairs,
                               const geometry::Adjacency& adjacency,
                               const geometry::FitRotationsOptions& options, float* maps,
                               float* residuals) {
  geometry::fit_rotations(P, Q, pairs, adjacency, options, maps, residuals);
}

std::vector<geometry::TriMesh> CpuBackend::marching_cubes(
    const std::vector<geometry::ScalarGridView>& grids, float iso) {
  return geometry::marching_cubes(grids, iso);
}

std::vector<geometry::ChamferHausdorff> CpuBackend::chamfer_hausdorff(
    const geometry::ShapeStackView& A, const geometry::ShapeStackView& B,
    const std::vector<geometry::ShapePair>& pairs) {
  return geometry::chamfer_hausdorff(A, B, pairs);
}

geometry::RowMatrixXd CpuBackend::chamfer_hausdorff(const geometry::ShapeStackView& A,
                                                    const geometry::ShapeStackView& B,
                                                    geometry::ChamferMeasure measure) {
  return geometry::chamfer_hausdorff(A, B, measure);
}

}  // namespace arapd::gpu
