#pragma once
// The vulkan backend: kernels as compute shaders (shaders/*.comp, embedded SPIR-V) over the
// runtime in vulkan_context.h / vulkan_buffer.h / vulkan_pipeline.h. This header is free of
// Vulkan types so callers need not see the Vulkan headers; it exists only in builds with
// ARAPD_WITH_VULKAN (make_backend is the usual way in).
//
// Kernels (issue 6): percentile (shaders/percentile.comp: a window bracketed by a sample of each
// row, selected in one read of the row, the exact radix select as fallback) is bit-exact with
// the cpu backend;
// chamfer_hausdorff (both forms) is implemented by brute force (shaders/chamfer_hausdorff.comp)
// or by uniform grids (shaders/chamfer_grid.comp; VulkanBackendOptions::chamfer_method): per-point
// float32 min squared distances, reduced on the host in double, equal to the cpu
// backend within a relative ~1e-6 of each distance (float32 rounding of the squared distance and
// of near-ties between candidates); fit_rotations (shaders/fit_rotations.comp: one invocation
// per (pair, vertex), ring sums and the svd3x3.cpp algorithm in float32 (its Jacobi rotation
// normalized by inversesqrt, see the shader), all three modes) is
// within 2e-5 l_i of the cpu backend in residual and 1e-4 in rigid/similarity map entries;
// marching_cubes (shaders/marching_cubes.comp: sign masks, edge and cube counts in one pass,
// exclusive prefix scans on the device (shaders/scan.comp), vertices and triangles at their
// scanned indices; all grids of a call in one batch, two submissions) gives F identical to the
// cpu backend and V within 1e-5 spacing (t in float32 on the device, mapped through the box in
// double on the host).

#include <cstdint>
#include <memory>

#include "gpu/backend.h"

namespace arapd::gpu {

// How chamfer_hausdorff finds nearest neighbours on the device.
enum class ChamferMethod {
  kAuto,        // kGrid on a CPU-type device (lavapipe), kBruteForce on a GPU
  kBruteForce,  // shaders/chamfer_hausdorff.comp: every query against every target point
  kGrid,        // shaders/chamfer_grid.comp: uniform grids built on the host (gpu/point_grid.h)
};

struct VulkanBackendOptions {
  // Upper bound on rows per percentile dispatch; 0 = as many as maxComputeWorkGroupCount[0] and
  // maxStorageBufferRange allow. Tests set it small to exercise the chunking.
  std::int64_t max_rows_per_dispatch = 0;
  // Upper bound on texels (16 bytes) of the percentile input view, which bounds rows per
  // dispatch too; 0 = maxTexelBufferElements. Tests set it small.
  std::int64_t max_percentile_texels = 0;
  // Let percentile, and marching_cubes for a single grid with nz % 4 == 0, read the caller's
  // array in place where the device can import host memory as device-local memory
  // (VK_EXT_external_memory_host: lavapipe), instead of copying it into a staging buffer. Tests
  // turn it off to cover the staging path on such devices.
  bool import_host_memory = true;
  // Upper bound on directed chamfer_hausdorff jobs (one set against another; two per pair) per
  // dispatch; 0 = as many as maxComputeWorkGroupCount[0] and maxStorageBufferRange allow.
  std::int64_t max_chamfer_jobs_per_dispatch = 0;
  // Brute force was the design's choice for real GPUs (unmeasured there so far); on lavapipe
  // the grid is 10x+ faster at 2048 points and up (docs/benchmarks.md). Both give the float32
  // minimum of the same squared distances.
  ChamferMethod chamfer_method = ChamferMethod::kAuto;
  // Upper bound on texels of the grid method's points and cells views (all grids of a call;
  // beyond it chamfer_hausdorff throws InputError naming the sizes); 0 = maxTexelBufferElements.
  // Tests set it small.
  std::int64_t max_chamfer_texels = 0;
  // Upper bound on (pair, vertex) items per fit_rotations dispatch; 0 = as many as
  // maxComputeWorkGroupCount[0] and maxStorageBufferRange allow. Tests set it small.
  std::int64_t max_fit_items_per_dispatch = 0;
  // Upper bound on texels of a fit_rotations points view (P shapes and their Q shapes are
  // grouped by pairs to fit); 0 = maxTexelBufferElements. Tests set it small.
  std::int64_t max_fit_texels = 0;
  // Upper bound on marching_cubes workgroups per grid in a pass, and per scan dispatch (their
  // invocations stride over the rest); 0 = as the device limits and the per-device default
  // allow. Tests set it small to exercise the striding.
  std::int64_t max_marching_cubes_groups_per_dispatch = 0;
  // Upper bound on the texels of a marching_cubes texel view (a batch's samples as rgba32f, its
  // work words as r32ui); 0 = maxTexelBufferElements. Tests set it small to split batches.
  std::int64_t max_marching_cubes_texels = 0;
};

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
