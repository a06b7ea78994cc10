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

// What one call convolves: the level's Laplacian and the resampling fused into it. The
// operators live in the module, which outlives the graph; their addresses travel through the
// autograd context as integers (as SparseOperator's own product does).
struct ConvOperators {
  const SparseOperator* laplacian = nullptr;
  const SparseOperator* up = nullptr;          // cheb_conv_upsampled
  const VertexSelection* selection = nullptr;  // cheb_conv_selected
  CsrView L, up_view, up_t_view;

  explicit ConvOperators(const SparseOperator* l, const SparseOperator* u = nullptr,
                         const VertexSelection* s = nullptr)
      : laplacian(l), up(u), selection(s), L(csr_view(l->matrix())) {
    if (up) {
      up_view = csr_view(up->matrix());
      up_t_view = csr_view(up->transpose());
    }
  }
  ChebResampling resampling() const {
    ChebResampling r;
    if (up) {
      r.up = &up_view;
      r.up_t = &up_t_view;
    }
    if (selection) {
      r.keep = selection->rows.data();
      r.kept = static_cast<std::int64_t>(selection->rows.size());
    }
    return r;
  }
  std::int64_t output_rows() const {
    return selection ? static_cast<std::int64_t>(selection->rows.size()) : laplacian->rows();
  }
};

// n is the Laplacian's size (x may hold the up-sampling's coarse rows).
ChebConvDims dims(const torch::Tensor& x, const torch::Tensor& weight, std::int64_t n) {
  return {x.size(0), n, x.size(2), weight.size(2), static_cast<int>(weight.size(0))};
}

torch::Tensor conv_forward(const ConvOperators& ops, const torch::Tensor& xc,
                           const torch::Tensor& wc, const torch::Tensor& bc, bool elu,
                           torch::Tensor* pre) {
  const ChebConvDims d = dims(xc, wc, ops.laplacian->rows());
  torch::Tensor y = torch::empty({d.batch, ops.output_rows(), d.c_out}, xc.options());
  if (pre && elu) *pre = torch::empty_like(y);
  cheb_conv_forward(d, ops.L, xc.data_ptr<float>(), wc.data_ptr<float>(), bc.data_ptr<float>(), elu,
                    y.data_ptr<float>(), pre && elu ? pre->data_ptr<float>() : nullptr,
                    geometry::best_simd_level(), ops.resampling());
  return y;
}

// The convolution (and its resampling) as one autograd node.
struct ChebConvFunction : public torch::autograd::Function<ChebConvFunction> {
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& x,
                               const torch::Tensor& weight, const torch::Tensor& bias,
                               std::int64_t ops_address, bool elu) {
    const auto& ops = *reinterpret_cast<const ConvOperators*>(ops_address);
    const torch::Tensor xc = x.contiguous(), wc = weight.contiguous(), bc = bias.contiguous();
    torch::Tensor pre;
    torch::Tensor y = conv_forward(ops, xc, wc, bc, elu, &pre);
    ctx->save_for_backward({xc, wc, pre});
    // The operators by value: the caller's ConvOperators is a temporary.
    ctx->saved_data["laplacian"] = reinterpret_cast<std::int64_t>(ops.laplacian);
    ctx->saved_data["up"] = reinterpret_cast<std::int64_t>(ops.up);
    ctx->saved_data["selection"] = reinterpret_cast<std::int64_t>(ops.selection);
    ctx->saved_data["elu"] = elu;
    return y;
  }

  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx,
                                                 torch::autograd::variable_list grad) {
    const auto saved = ctx->get_saved_variables();
    const torch::Tensor &x = saved[0], &weight = saved[1], &pre = saved[2];
    const ConvOperators ops(
        reinterpret_cast<const SparseOperator*>(ctx->saved_data["laplacian"].toInt()),
        reinterpret_cast<const SparseOperator*>(ctx->saved_data["up"].toInt()),
        reinterpret_cast<const VertexSelection*>(ctx->saved_data["selection"].toInt()));
    const bool elu = ctx->saved_data["elu"].toBool();
    const torch::Tensor dy = grad[0].contiguous();
    const ChebConvDims d = dims(x, weight, ops.laplacian->rows());
    torch::Tensor dx = ctx->needs_input_grad(0) ? torch::empty_like(x) : torch::Tensor();
    torch::Tensor dweight = torch::empty_like(weight), dbias = torch::empty({d.c_out}, x.options());
    cheb_conv_backward(d, ops.L, x.data_ptr<float>(), weight.data_ptr<float>(),
                       elu ? pre.data_ptr<float>() : nullptr, elu, dy.data_ptr<float>(),
                       dx.defined() ? dx.data_ptr<float>() : nullptr, dweight.data_ptr<float>(),
                       dbias.data_ptr<float>(), geometry::best_simd_level(), ops.resampling());
    return {dx, dweight, dbias, torch::Tensor(), torch::Tensor()};
  }
};

void check_float_cpu(const torch::Tensor& t, const char* name) {
  TORCH_CHECK(t.scalar_type() == torch::kFloat && t.is_cpu(), "cheb_conv: ", name,
              " must be a float32 CPU tensor, got ", t.scalar_type(), " on ", t.device());
}

// Checks, then runs the convolution of `ops` with or without a graph. x holds x_rows rows.
torch::Tensor convolve(const ConvOperators& ops, std::int64_t x_rows, const char* x_for,
                       const torch::Tensor& x, const torch::Tensor& weight,
                       const torch::Tensor& bias, ChebActivation activation, bool check_finite) {
  const SparseOperator& laplacian = *ops.laplacian;
  const std::int64_t n = laplacian.rows();
  TORCH_CHECK(laplacian.cols() == n, "cheb_conv: the Laplacian must be square, got (", n, ", ",
              laplacian.cols(), ")");
  TORCH_CHECK(x.dim() == 3 && x.size(1) == x_rows, "cheb_conv: x must be (B, ", x_rows,
              ", C_in) for ", x_for, ", got ", x.sizes());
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
                bad < 0 ? 0.f : xc.data_ptr<float>()[bad], ") at shape ",
                bad / (x_rows * x.size(2)), ", vertex ", bad / x.size(2) % x_rows, ", channel ",
                bad % x.size(2));
  }
  const bool elu = activation == ChebActivation::kElu;
  if (torch::GradMode::is_enabled() &&
      (x.requires_grad() || weight.requires_grad() || bias.requires_grad()))
    return ChebConvFunction::apply(x, weight, bias, reinterpret_cast<std::int64_t>(&ops), elu);
  // No graph to record: the forward alone, without keeping the pre-activation.
  return conv_forward(ops, x.contiguous(), weight.contiguous(), bias.contiguous(), elu, nullptr);
}

}  // namespace

std::optional<VertexSelection> vertex_selection(const SparseOperator& down) {
  const SparseOperator::Matrix& m = down.matrix();
  VertexSelection s;
  s.rows.reserve(m.rows());
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    const int begin = m.outerIndexPtr()[i], end = m.outerIndexPtr()[i + 1];
    if (end - begin != 1 || m.valuePtr()[begin] != 1.f) return std::nullopt;
    s.rows.push_back(m.innerIndexPtr()[begin]);
  }
  return s;
}

torch::Tensor cheb_conv(const torch::Tensor& x, const torch::Tensor& weight,
                        const torch::Tensor& bias, const SparseOperator& laplacian,
                        ChebActivation activation, bool check_finite) {
  const ConvOperators ops(&laplacian);
  return convolve(ops, laplacian.rows(), "this level's Laplacian", x, weight, bias, activation,
                  check_finite);
}

torch::Tensor cheb_conv_upsampled(const torch::Tensor& x, const torch::Tensor& weight,
                                  const torch::Tensor& bias, const SparseOperator& up,
                                  const SparseOperator& laplacian, ChebActivation activation) {
  TORCH_CHECK(up.rows() == laplacian.rows(), "cheb_conv_upsampled: the up-sampling has ", up.rows(),
              " rows, the Laplacian ", laplacian.rows());
  const ConvOperators ops(&laplacian, &up);
  return convolve(ops, up.cols(), "this up-sampling's coarse level", x, weight, bias, activation,
                  /*check_finite=*/false);
}

torch::Tensor cheb_conv_selected(const torch::Tensor& x, const torch::Tensor& weight,
                                 const torch::Tensor& bias, const SparseOperator& laplacian,
                                 const VertexSelection& selection, ChebActivation activation,
                                 bool check_finite) {
  for (const int r : selection.rows)
    TORCH_CHECK(r >= 0 && r < laplacian.rows(), "cheb_conv_selected: selected vertex ", r,
                " is outside the level's ", laplacian.rows(), " vertices");
  const ConvOperators ops(&laplacian, nullptr, &selection);
  return convolve(ops, laplacian.rows(), "this level's Laplacian", x, weight, bias, activation,
                  check_finite);
}

}  // namespace arapd::learn
