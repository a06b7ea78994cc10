// The cuda backend's percentile (gpu/cuda/cuda_backend.h): host entry point and device entry
// point over cuda::launch_percentile (gpu/cuda/percentile.cu).
#include <cstdint>
#include <string>

#include "geometry/core/error.h"
#include "geometry/kernels/percentile_rank.h"
#include "gpu/argument_checks.h"
#include "gpu/cuda/cuda_backend.h"
#include "gpu/cuda/cuda_context.h"
#include "gpu/cuda/kernels.h"

namespace arapd::gpu {
namespace {

using cuda::check;

// The 0-based nearest rank (geometry::percentile_rank) as the kernel takes it.
std::uint32_t zero_based_rank(std::int64_t cols, double p) {
  if (cols > std::int64_t{0xffffffff}) {
    throw geometry::InputError("percentile: rows of " + std::to_string(cols) +
                               " values exceed the cuda backend's 2^32 - 1");
  }
  return static_cast<std::uint32_t>(geometry::percentile_rank(p, cols) - 1);
}

}  // namespace

void CudaBackend::percentile(const float* values, std::int64_t rows, std::int64_t cols, double p,
                             float* out) {
  check_percentile_args(rows, cols, p);
  if (rows <= 0) return;
  const std::uint32_t rank = zero_based_rank(cols, p);
  DeviceGuard guard(context_->device);
  const auto* d_values = static_cast<const float*>(context_->upload(
      CudaContext::kIn, values, static_cast<std::size_t>(rows * cols) * sizeof(float)));
  float* d_out = context_->buffer_as<float>(CudaContext::kOut, static_cast<std::size_t>(rows));
  cuda::launch_percentile(d_values, rows, cols, rank, d_out, context_->stream);
  context_->download(out, d_out, static_cast<std::size_t>(rows) * sizeof(float));
  context_->sync("percentile");
}

void CudaBackend::percentile_device(const float* values, std::int64_t rows, std::int64_t cols,
                                    double p, float* out, void* stream) {
  check_percentile_args(rows, cols, p);
  if (rows <= 0) return;
  if (values == nullptr || out == nullptr) {
    throw geometry::InputError("percentile_device: null device pointer");
  }
  const std::uint32_t rank = zero_based_rank(cols, p);
  DeviceGuard guard(context_->device);
  const cudaStream_t s = context_->stream_of(stream);
  cuda::launch_percentile(values, rows, cols, rank, out, s);
  check(cudaStreamSynchronize(s), "percentile_device");
}

}  // namespace arapd::gpu
