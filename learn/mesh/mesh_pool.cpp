#include "learn/mesh/mesh_pool.h"

#include "geometry/kernels/svd3x3.h"
#include "learn/mesh/cheb_conv_kernels.h"

namespace arapd::learn {
namespace {

torch::Tensor pool(const SparseOperator::Matrix& m, const torch::Tensor& x) {
  const torch::Tensor xc = x.contiguous();
  torch::Tensor y = torch::empty({xc.size(0), m.rows(), xc.size(2)}, xc.options());
  sparse_pool(csr_view(m), xc.size(0), xc.size(2), xc.data_ptr<float>(), y.data_ptr<float>(),
              geometry::best_simd_level());
  return y;
}

// y_b = M x_b with dx_b = M^T dy_b; the operator's address travels through the context.
struct MeshPoolFunction : public torch::autograd::Function<MeshPoolFunction> {
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& x,
                               std::int64_t op) {
    ctx->saved_data["op"] = op;
    return pool(reinterpret_cast<const SparseOperator*>(op)->matrix(), x);
  }
  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx,
                                                 torch::autograd::variable_list grad) {
    const auto* op = reinterpret_cast<const SparseOperator*>(ctx->saved_data["op"].toInt());
    return {pool(op->transpose(), grad[0]), torch::Tensor()};
  }
};

}  // namespace

torch::Tensor mesh_pool(const torch::Tensor& x, const SparseOperator& pooling) {
  TORCH_CHECK(x.dim() == 3 && x.size(1) == pooling.cols(), "mesh_pool: x must be (B, ",
              pooling.cols(), ", C) for this (", pooling.rows(), ", ", pooling.cols(),
              ") pooling matrix, got ", x.sizes());
  TORCH_CHECK(x.scalar_type() == torch::kFloat && x.is_cpu(),
              "mesh_pool: x must be a float32 CPU tensor, got ", x.scalar_type(), " on ",
              x.device());
  if (torch::GradMode::is_enabled() && x.requires_grad())
    return MeshPoolFunction::apply(x, reinterpret_cast<std::int64_t>(&pooling));
  return pool(pooling.matrix(), x);
}

}  // namespace arapd::learn
