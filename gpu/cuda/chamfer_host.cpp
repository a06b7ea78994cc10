// The cuda backend's chamfer_hausdorff (gpu/cuda/cuda_backend.h): pairs, the all-pairs matrix
// and the device entry point over the launchers of gpu/cuda/chamfer_hausdorff.cu.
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

// The measure argument of cuda::launch_chamfer_measure (gpu/cuda/kernels.h).
int measure_code(geometry::ChamferMeasure measure) {
  switch (measure) {
    case geometry::ChamferMeasure::kChamfer:
      return 0;
    case geometry::ChamferMeasure::kChamferSquared:
      return 1;
    case geometry::ChamferMeasure::kHausdorff:
      return 2;
  }
  throw std::invalid_argument("chamfer_hausdorff: invalid ChamferMeasure");
}

// Directed sums of every pair (3 doubles per job, 2 jobs per pair) into kOut; A and B device.
double* chamfer_sums(CudaContext& context, cuda::ChamferArgs& a, cudaStream_t s) {
  double* scratch =
      context.buffer_as<double>(CudaContext::kScratch, cuda::chamfer_scratch_doubles(a));
  double* sums = context.buffer_as<double>(CudaContext::kOut, 6 * a.num_pairs);
  cuda::launch_chamfer_sums(a, scratch, sums, s);
  return sums;
}

// The all-pairs matrix of one collection against itself: only the pairs a < b on the device (half
// the work; the collection uploaded once and read as both sides), their measures downloaded
// and mirrored; the diagonal is 0, as geometry::ChamferHausdorffSolver::solve(measure) has it.
geometry::RowMatrixXd chamfer_matrix_of_one(CudaContext& context, const geometry::ShapeStackView& A,
                                            geometry::ChamferMeasure measure) {
  geometry::RowMatrixXd m = geometry::RowMatrixXd::Zero(A.num_shapes, A.num_shapes);
  const std::vector<geometry::ShapePair> pairs = all_pairs(A, A);
  if (pairs.empty()) return m;
  cuda::ChamferArgs a;
  a.A = static_cast<const float*>(context.upload(
      CudaContext::kIn, A.data, static_cast<std::size_t>(3 * A.num_shapes * A.num_points) * 4));
  a.B = a.A;
  std::vector<std::int32_t> flat(2 * pairs.size());
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    flat[2 * k] = pairs[k].a;
    flat[2 * k + 1] = pairs[k].b;
  }
  a.pairs = static_cast<const std::int32_t*>(
      context.upload(CudaContext::kPairs, flat.data(), flat.size() * sizeof(std::int32_t)));
  a.num_a = a.num_b = A.num_shapes;
  a.na = a.nb = A.num_points;
  a.num_pairs = static_cast<std::int64_t>(pairs.size());
  const double* sums = chamfer_sums(context, a, context.stream);
  double* d_out = context.buffer_as<double>(CudaContext::kOut2, pairs.size());
  cuda::launch_chamfer_measure(a, sums, measure_code(measure), d_out, context.stream);
  std::vector<double> v(pairs.size());
  context.download(v.data(), d_out, v.size() * sizeof(double));
  context.sync("chamfer_hausdorff (all pairs of one collection)");
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    m(pairs[k].a, pairs[k].b) = m(pairs[k].b, pairs[k].a) = v[k];
  }
  return m;
}

// Both stacks uploaded once, every pair's two directed jobs on the device (sums in double),
// 6 doubles per pair downloaded, the measures formed on the host as on the CPU.
std::vector<geometry::ChamferHausdorff> chamfer_pairs(
    CudaContext& context, const geometry::ShapeStackView& A, const geometry::ShapeStackView& B,
    const std::vector<geometry::ShapePair>& pairs) {
  if (pairs.empty()) return {};
  cuda::ChamferArgs a;
  a.A = static_cast<const float*>(context.upload(
      CudaContext::kIn, A.data, static_cast<std::size_t>(3 * A.num_shapes * A.num_points) * 4));
  a.B = static_cast<const float*>(context.upload(
      CudaContext::kIn2, B.data, static_cast<std::size_t>(3 * B.num_shapes * B.num_points) * 4));
  std::vector<std::int32_t> flat(2 * pairs.size());
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    flat[2 * k] = pairs[k].a;
    flat[2 * k + 1] = pairs[k].b;
  }
  a.pairs = static_cast<const std::int32_t*>(
      context.upload(CudaContext::kPairs, flat.data(), flat.size() * sizeof(std::int32_t)));
  a.num_a = A.num_shapes;
  a.na = A.num_points;
  a.num_b = B.num_shapes;
  a.nb = B.num_points;
  a.num_pairs = static_cast<std::int64_t>(pairs.size());
  const double* sums = chamfer_sums(context, a, context.stream);
  std::vector<double> host(6 * pairs.size());
  context.download(host.data(), sums, host.size() * sizeof(double));
  context.sync("chamfer_hausdorff");
  std::vector<geometry::ChamferHausdorff> out(pairs.size());
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    const double* s = host.data() + 6 * k;
    geometry::DirectedDistanceSums ab, ba;
    ab.sum = s[0];
    ab.sum_sq = s[1];
    ab.max = s[2];
    ab.count = static_cast<std::size_t>(A.num_points);
    ba.sum = s[3];
    ba.sum_sq = s[4];
    ba.max = s[5];
    ba.count = static_cast<std::size_t>(B.num_points);
    out[k] = geometry::chamfer_hausdorff_from_sums(ab, ba);
  }
  return out;
}

}  // namespace

std::vector<geometry::ChamferHausdorff> CudaBackend::chamfer_hausdorff(
    const geometry::ShapeStackView& A, const geometry::ShapeStackView& B,
    const std::vector<geometry::ShapePair>& pairs) {
  check_chamfer_pairs(A, B, pairs);
  DeviceGuard guard(context_->device);
  return chamfer_pairs(*context_, A, B, pairs);
}

geometry::RowMatrixXd CudaBackend::chamfer_hausdorff(const geometry::ShapeStackView& A,
                                                     const geometry::ShapeStackView& B,
                                                     geometry::ChamferMeasure measure) {
  check_chamfer_all(A, B);
  geometry::RowMatrixXd m(A.num_shapes, B.num_shapes);
  if (m.size() == 0) return m;
  DeviceGuard guard(context_->device);
  if (same_collection(A, B)) return chamfer_matrix_of_one(*context_, A, measure);
  const auto* d_A = static_cast<const float*>(context_->upload(
      CudaContext::kIn, A.data, static_cast<std::size_t>(3 * A.num_shapes * A.num_points) * 4));
  const auto* d_B = static_cast<const float*>(context_->upload(
      CudaContext::kIn2, B.data, static_cast<std::size_t>(3 * B.num_shapes * B.num_points) * 4));
  double* d_out =
      context_->buffer_as<double>(CudaContext::kOut2, static_cast<std::size_t>(m.size()));
  chamfer_cost_matrix_device(d_A, A.num_shapes, A.num_points, d_B, B.num_shapes, B.num_points,
                             measure, d_out, context_->stream);
  context_->download(m.data(), d_out, static_cast<std::size_t>(m.size()) * sizeof(double));
  context_->sync("chamfer_hausdorff (all pairs)");
  return m;
}

void CudaBackend::chamfer_cost_matrix_device(const float* A, std::int64_t num_a, std::int64_t na,
                                             const float* B, std::int64_t num_b, std::int64_t nb,
                                             geometry::ChamferMeasure measure, double* out,
                                             void* stream) {
  if (num_a < 0 || num_b < 0) {
    throw geometry::InputError("chamfer_cost_matrix_device: negative shape count");
  }
  if (num_a == 0 || num_b == 0) return;
  if (na < 1 || nb < 1) {
    throw geometry::InputError(
        "chamfer_cost_matrix_device: empty point set (expected at least one point)");
  }
  if (A == nullptr || B == nullptr || out == nullptr) {
    throw geometry::InputError("chamfer_cost_matrix_device: null device pointer");
  }
  const int m = measure_code(measure);
  DeviceGuard guard(context_->device);
  const cudaStream_t s = context_->stream_of(stream);
  cuda::ChamferArgs a;
  a.A = A;
  a.B = B;
  a.num_a = num_a;
  a.na = na;
  a.num_b = num_b;
  a.nb = nb;
  a.num_pairs = num_a * num_b;
  const double* sums = chamfer_sums(*context_, a, s);
  cuda::launch_chamfer_measure(a, sums, m, out, s);
  check(cudaStreamSynchronize(s), "chamfer_cost_matrix_device");
}

}  // namespace arapd::gpu
