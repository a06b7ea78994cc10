// The cuda backend's fit_rotations (gpu/cuda/cuda_backend.h): host entry point and device entry
// points over cuda::launch_fit_rotations and cuda::launch_fit_rotations_bare
// (gpu/cuda/fit_rotations.cu), the CSR adjacency cached on the device (CudaContext).
#include <cstdint>
#include <stdexcept>
#include <vector>

#include "geometry/core/error.h"
#include "gpu/argument_checks.h"
#include "gpu/cuda/cuda_backend.h"
#include "gpu/cuda/cuda_context.h"
#include "gpu/cuda/kernels.h"

namespace arapd::gpu {
namespace {

using cuda::check;

int fit_mode(geometry::FitMode mode) {
  switch (mode) {
    case geometry::FitMode::kRigid:
      return 0;
    case geometry::FitMode::kSimilarity:
      return 1;
    case geometry::FitMode::kAffine:
      return 2;
  }
  throw std::invalid_argument("fit_rotations: invalid FitMode");
}

// Sizes checked; the fit kernel on device pointers.
void fit(CudaContext& context, const float* P, std::int64_t num_p, const float* Q,
         std::int64_t num_q, std::int64_t n, const std::int32_t* pairs,
         const geometry::Adjacency& adjacency, const geometry::FitRotationsOptions& options,
         float* maps, float* residuals, cudaStream_t s) {
  cuda::FitRotationsArgs a;
  context.use_adjacency(adjacency, s, &a.offsets, &a.neighbors);
  a.P = P;
  a.Q = Q;
  a.pairs = pairs;
  a.num_p = num_p;
  a.num_q = num_q;
  a.n = n;
  a.mode = fit_mode(options.mode);
  a.rcond = static_cast<float>(options.affine_rcond);
  a.maps = maps;
  a.residuals = residuals;
  cuda::launch_fit_rotations(a, s);
}

}  // namespace

void CudaBackend::fit_rotations(const geometry::ShapeStackView& P,
                                const geometry::ShapeStackView& Q,
                                const std::vector<geometry::Index>& pairs,
                                const geometry::Adjacency& adjacency,
                                const geometry::FitRotationsOptions& options, float* maps,
                                float* residuals) {
  check_fit_args(P, Q, pairs, adjacency, options);
  const std::int64_t n = P.num_points;
  if (n == 0 || P.num_shapes == 0 || (!maps && !residuals)) return;
  DeviceGuard guard(context_->device);
  const std::int64_t items = P.num_shapes * n;
  const auto* d_P = static_cast<const float*>(context_->upload(
      CudaContext::kIn, P.data, static_cast<std::size_t>(3 * items) * sizeof(float)));
  const auto* d_Q = static_cast<const float*>(context_->upload(
      CudaContext::kIn2, Q.data, static_cast<std::size_t>(3 * Q.num_shapes * n) * sizeof(float)));
  const auto* d_pairs = static_cast<const std::int32_t*>(
      context_->upload(CudaContext::kPairs, pairs.data(), pairs.size() * sizeof(std::int32_t)));
  float* d_maps = maps ? context_->buffer_as<float>(CudaContext::kOut, 9 * items) : nullptr;
  float* d_res = residuals ? context_->buffer_as<float>(CudaContext::kOut2, items) : nullptr;
  fit(*context_, d_P, P.num_shapes, d_Q, Q.num_shapes, n, d_pairs, adjacency, options, d_maps,
      d_res, context_->stream);
  if (maps) context_->download(maps, d_maps, 9 * items * sizeof(float));
  if (residuals) context_->download(residuals, d_res, items * sizeof(float));
  context_->sync("fit_rotations");
}

void CudaBackend::fit_rotations_device(const float* P, std::int64_t num_p, const float* Q,
                                       std::int64_t num_q, std::int64_t n,
                                       const std::int32_t* pairs,
                                       const geometry::Adjacency& adjacency,
                                       const geometry::FitRotationsOptions& options, float* maps,
                                       float* residuals, void* stream) {
  check_fit_sizes("P", n, adjacency);
  check_fit_options(options);
  if (num_p < 0 || num_q < 0) throw geometry::InputError("fit_rotations: negative shape count");
  if (n == 0 || num_p == 0 || (!maps && !residuals)) return;
  if (P == nullptr || Q == nullptr || pairs == nullptr || num_q == 0) {
    throw geometry::InputError("fit_rotations_device: null device pointer or empty Q set");
  }
  DeviceGuard guard(context_->device);
  const cudaStream_t s = context_->stream_of(stream);
  fit(*context_, P, num_p, Q, num_q, n, pairs, adjacency, options, maps, residuals, s);
  check(cudaStreamSynchronize(s), "fit_rotations_device");
}

void CudaBackend::fit_rotations_bare_device(const float* M, std::int64_t count, float* R,
                                            void* stream) {
  if (count <= 0) return;
  if (M == nullptr || R == nullptr) {
    throw geometry::InputError("fit_rotations_bare_device: null device pointer");
  }
  DeviceGuard guard(context_->device);
  const cudaStream_t s = context_->stream_of(stream);
  cuda::launch_fit_rotations_bare(M, count, R, s);
  check(cudaStreamSynchronize(s), "fit_rotations_bare_device");
}

}  // namespace arapd::gpu
