#include "learn/mesh/cheb_conv.h"

#include <cstring>

#include "geometry/kernels/svd3x3.h"
#include "learn/mesh/cheb_conv_kernels.h"

namespace arapd::learn {
namespace {

// The index of the first non-finite value of p[0 .. count), or -1: exponent bits all set. An
// integer test, so the loop vectorizes without -ffast-math.
std::int64_t first_non_finite(const float* p, std::int64_t count) {
  constexpr std::uint32_t kExponent = 0x7f800000u;
  std::uint32_t bad = 0;
  for (std::int64_t i = 0; i < count; ++i) {
    std::uint32_t u;
    std::memcpy(&u, p + i, sizeof u);
    bad |= static_cast<std::uint32_t>((u & kExponent) == kExponent);
  }
  if (!bad) return -1;
  for (std::int64_t i = 0; i < count; ++i) {
    std::uint32_t u;
    std::memcpy(&u, p + i, sizeof u);
    if ((u & kExponent) == kExponent) return i;
  }
  return -1;
}

ChebConvDims dims(const torch::Tensor& x, const torch::Tensor& weight) {
  return {x.size(0), x.size(1), x.size(2), weight.size(2), static_cast<int>(weight.size(0))};
}

// The convolution as one autograd node. The Laplacian's address travels through the context
// (as SparseOperator's own product does): the module owns it and outlives the graph.
struct ChebConvFunction : public torch::autograd::Function<ChebConvFunction> {
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& x,
                               const torch::Tensor& weight, const torch::Tensor& bias,
                               std::int64_t op, bool elu) {
    const auto* laplacian = reinterpret_cast<const SparseOperator*>(op);
    const torch::Tensor xc = x.contiguous(), wc = weight.contiguous(), bc = bias.contiguous();
    const ChebConvDims d = dims(xc, wc);
    torch::Tensor y = torch::empty({d.batch, d.n, d.c_out}, xc.options());
    torch::Tensor pre = elu ? torch::empty_like(y) : torch::Tensor();
    cheb_conv_forward(d, csr_view(laplacian->matrix()), xc.data_ptr<float>(), wc.data_ptr<float>(),
                      bc.data_ptr<float>(), elu, y.data_ptr<float>(),
                      elu ? pre.data_ptr<float>() : nullptr, geometry::best_simd_level());
    ctx->save_for_backward({xc, wc, pre});
    ctx->saved_data["op"] = op;
    ctx->saved_data["elu"] = elu;
    return y;
  }

  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx,
                                                 torch::autograd::variable_list grad) {
    const auto saved = ctx->get_saved_variables();
    const torch::Tensor &x = saved[0], &weight = saved[1], &pre = saved[2];
    const auto* laplacian = reinterpret_cast<const SparseOperator*>(ctx->saved_data["op"].toInt());
    const bool elu = ctx->saved_data["elu"].toBool();
    const torch::Tensor dy = grad[0].contiguous();
    const ChebConvDims d = dims(x, weight);
    torch::Tensor dx = ctx->needs_input_grad(0) ? torch::empty_like(x) : torch::Tensor();
    torch::Tensor dweight = torch::empty_like(weight), dbias = torch::empty({d.c_out}, x.options());
    cheb_conv_backward(d, csr_view(laplacian->matrix()), x.data_ptr<float>(),
                       weight.data_ptr<float>(), elu ? pre.data_ptr<float>() : nullptr, elu,
                       dy.data_ptr<float>(), dx.defined() ? dx.data_ptr<float>() : nullptr,
                       dweight.data_ptr<float>(), dbias.data_ptr<float>(),
                       geometry::best_simd_level());
    return {dx, dweight, dbias, torch::Tensor(), torch::Tensor()};
  }
};

void check_float_cpu(const torch::Tensor& t, const char* name) {
  TORCH_CHECK(t.scalar_type() == torch::kFloat && t.is_cpu(), "cheb_conv: ", name,
              " must be a float32 CPU tensor, got ", t.scalar_type(), " on ", t.device());
}

}  // namespace

torch::Tensor cheb_conv(const torch::Tensor& x, const torch::Tensor& weight,
                        const torch::Tensor& bias, const SparseOperator& laplacian,
                        ChebActivation activation, bool check_finite) {
  const std::int64_t n = laplacian.rows();
  TORCH_CHECK(laplacian.cols() == n, "cheb_conv: the Laplacian must be square, got (", n, ", ",
              laplacian.cols(), ")");
  TORCH_CHECK(x.dim() == 3 && x.size(1) == n, "cheb_conv: x must be (B, ", n,
              ", C_in) for this level's Laplacian, got ", x.sizes());
  TORCH_CHECK(weight.dim() == 3 && weight.size(0) >= 1 && weight.size(1) == x.size(2),
              "cheb_conv: weight must be (K >= 1, ", x.size(2), ", C_out) for x ", x.sizes(),
              ", got ", weight.sizes());
  TORCH_CHECK(bias.dim() == 1 && bias.size(0) == weight.size(2), "cheb_conv: bias must be (",
              weight.size(2), ") for weight ", weight.sizes(), ", got ", bias.sizes());
  check_float_cpu(x, "x");
  check_float_cpu(weight, "weight");
  check_float_cpu(bias, "bias");
  if (check_finite) {
    const torch::Tensor xc = x.contiguous();
    const std::int64_t bad = first_non_finite(xc.data_ptr<float>(), xc.numel());
    TORCH_CHECK(bad < 0, "cheb_conv: x ", x.sizes(), " holds a non-finite value (",
                bad < 0 ? 0.f : xc.data_ptr<float>()[bad], ") at shape ", bad / (n * x.size(2)),
                ", vertex ", bad / x.size(2) % n, ", channel ", bad % x.size(2));
  }
  const bool elu = activation == ChebActivation::kElu;
  if (torch::GradMode::is_enabled() &&
      (x.requires_grad() || weight.requires_grad() || bias.requires_grad()))
    return ChebConvFunction::apply(x, weight, bias, reinterpret_cast<std::int64_t>(&laplacian),
                                   elu);
  // No graph to record: the forward alone, without keeping the pre-activation.
  const torch::Tensor xc = x.contiguous(), wc = weight.contiguous(), bc = bias.contiguous();
  const ChebConvDims d = dims(xc, wc);
  torch::Tensor y = torch::empty({d.batch, d.n, d.c_out}, xc.options());
  cheb_conv_forward(d, csr_view(laplacian.matrix()), xc.data_ptr<float>(), wc.data_ptr<float>(),
                    bc.data_ptr<float>(), elu, y.data_ptr<float>(), nullptr,
                    geometry::best_simd_level());
  return y;
}

}  // namespace arapd::learn
