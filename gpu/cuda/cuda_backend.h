#pragma once
// The cuda backend (issue 7): the four kernel families as CUDA C++ kernels (gpu/cuda/*.cu) on one
// NVIDIA GPU. This header is free of CUDA types, so callers need not see the CUDA headers; it
// exists only in builds with ARAPD_WITH_CUDA (make_backend(BackendKind::kCuda), gpu/make_backend.h,
// is the usual way in).
//
// Kernels and how they compare with the cpu backend (the tolerances of geometry/):
//   percentile       per-row radix select (gpu/cuda/percentile.cu, the algorithm of
//                    shaders/percentile.comp): bit-identical.
//   fit_rotations    one thread per (pair, vertex): CSR 1-ring sums and the McAdams 3x3 SVD of
//                    geometry/kernels/svd3x3.cpp in float32, rigid / similarity / affine: residuals
//                    within 2e-5 l_i, rigid and similarity maps within 1e-4 (the vulkan bounds).
//   marching_cubes   classify, cub::DeviceScan, generate, all on the device: F identical, V
//                    identical (t and positions in double, unfused, as on the CPU).
//   chamfer_hausdorff tiled brute force, float32 squared distances, sqrt and sums in double on
//                    the device: within a relative ~1e-6 of each distance (float32 rounding and
//                    near-ties between candidates).
//
// The entry points of each kernel family are in gpu/cuda/<family>_host.cpp, over the runtime of
// gpu/cuda/cuda_context.h. Host entry points (the Backend interface) upload their inputs, run every
// kernel of the call on the backend's stream and download the results once at the end; the only
// other read-back is marching cubes' vertex and triangle totals (16 bytes per grid), which size the
// output. Device buffers come from a pool kept by the backend: a call whose sizes do not exceed an
// earlier call's allocates nothing (device_allocations() counts cudaMalloc calls).
//
// Device entry points (the *_device methods) take device pointers, e.g. the data_ptr() of
// contiguous LibTorch CUDA tensors on this backend's device (float32 values, int32 indices), so
// tensors are handed over without a copy. They enqueue on `stream` (a cudaStream_t passed as
// void*, e.g. at::cuda::getCurrentCUDAStream().stream(); nullptr = the backend's own stream),
// wait for it, and return with the outputs written. Sizes are checked on the host; the values
// are not (they never leave the device): NaN/Inf coordinates give NaN/Inf results, and a pair
// index out of range gives NaN maps and residuals for that pair instead of reading out of bounds.
// The device is selected with cudaSetDevice before every call, so a caller on another device is
// served too (its current device is restored).

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "gpu/backend.h"

namespace arapd::gpu {

struct CudaContext;

class CudaBackend final : public Backend {
 public:
  // Uses CUDA device `device`, or when device < 0 the one ARAPD_CUDA_DEVICE names (an index), or
  // device 0. Creates the stream, uploads the marching cubes case table and checks that the
  // kernels were built for the device's architecture. Throws std::runtime_error starting "no
  // usable CUDA device (" with the reason (no driver, no device, index out of range, no kernel
  // image for this architecture).
  explicit CudaBackend(int device = -1);
  ~CudaBackend() override;

  std::string name() const override { return "cuda"; }
  // e.g. "NVIDIA H100 80GB HBM3 (CUDA device 0, sm_90, 79.1 GiB)".
  std::string device_name() const override;
  std::int64_t device_allocations() const override;
  // The CUDA device index this backend runs on.
  int device() const;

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

  // ---- device entry points (see the file comment) ----

  // percentile on the device: values rows by cols float32 (row-major), out rows floats; same
  // definition and argument checks as percentile().
  void percentile_device(const float* values, std::int64_t rows, std::int64_t cols, double p,
                         float* out, void* stream = nullptr);

  // fit_rotations on the device. P: num_p shapes of n points ((num_p, n, 3) float32), Q: num_q
  // shapes of n points, pairs: num_p int32 indices into Q (device), maps: null or num_p * n * 9
  // floats, residuals: null or num_p * n floats (device). The adjacency (host, n vertices) is
  // uploaded on first use and cached: later calls with an equal adjacency upload nothing.
  void fit_rotations_device(const float* P, std::int64_t num_p, const float* Q, std::int64_t num_q,
                            std::int64_t n, const std::int32_t* pairs,
                            const geometry::Adjacency& adjacency,
                            const geometry::FitRotationsOptions& options, float* maps,
                            float* residuals, void* stream = nullptr);

  // Bare rotation fits on the device (geometry::fit_rotations(count, M, R)): R_m = V U^T for
  // M_m = U S V^T; M, R: count row-major 3x3 float32 matrices.
  void fit_rotations_bare_device(const float* M, std::int64_t count, float* R,
                                 void* stream = nullptr);

  // The all-pairs matrix of chamfer_hausdorff on the device: out (device, num_a * num_b doubles,
  // row-major) = `measure` between shape a of A ((num_a, na, 3) float32) and shape b of B
  // ((num_b, nb, 3)); na, nb >= 1.
  void chamfer_cost_matrix_device(const float* A, std::int64_t num_a, std::int64_t na,
                                  const float* B, std::int64_t num_b, std::int64_t nb,
                                  geometry::ChamferMeasure measure, double* out,
                                  void* stream = nullptr);

 private:
  std::unique_ptr<CudaContext> context_;  // gpu/cuda/cuda_context.h
};

}  // namespace arapd::gpu
