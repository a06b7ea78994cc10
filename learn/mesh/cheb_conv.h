#pragma once
// The fused Chebyshev convolution of the mesh autoencoder: one autograd node with a hand-written
// forward and backward (cheb_conv_kernels.h) in place of the ~3 K LibTorch ops of the reference
// (ChebConvImpl::forward in mesh_autoencoder.h), with the ELU that follows it folded in.

#include <optional>
#include <vector>

#include <torch/torch.h>

#include "learn/common/tensor_convert.h"

namespace arapd::learn {

enum class ChebActivation {
  kNone,  // y = s
  kElu,   // y = ELU(s), alpha = 1 (the autoencoder's activation after every hidden convolution)
};

// y = act(s), s = sum_{k<K} T_k(L~) x W_k + b (Defferrard et al. 2016, eq. 4-5; T_0 = I,
// T_1 = L~, T_k = 2 L~ T_{k-1} - T_{k-2}), per shape, in batch-major layout:
//   x       (B, n, C_in) float32 CPU, finite when check_finite (the first layer's input);
//   weight  (K, C_in, C_out) float32 CPU, bias (C_out);
//   laplacian  the level's (n, n) chebyshev_laplacian (symmetric: the backward relies on it),
//              owned by the caller for as long as the graph lives;
// returns (B, n, C_out), differentiable with respect to x, weight and bias. Bad shapes, dtypes
// or devices (and non-finite x when checked) throw c10::Error naming the tensor and its shape.
torch::Tensor cheb_conv(const torch::Tensor& x, const torch::Tensor& weight,
                        const torch::Tensor& bias, const SparseOperator& laplacian,
                        ChebActivation activation, bool check_finite = true);

// The rows a down-sampling keeps, when it is a vertex selection (one entry of 1 per row, as
// COMA's D; MeshHierarchy's down matrices are).
struct VertexSelection {
  std::vector<int> rows;  // rows[i]: the fine vertex that coarse vertex i is
};
// down's selection, or nullopt when some row is not a single 1.
std::optional<VertexSelection> vertex_selection(const SparseOperator& down);

// cheb_conv(mesh_pool(x, up), ...) as one node, x (B, up.cols(), C_in): since U x W_k =
// U (x W_k), the dense products run on the coarse rows, 4x fewer at COMA's pooling factor 4
// (cheb_conv_kernels.h, ChebResampling). Same results up to float rounding. `up` (n x m, n the
// Laplacian's size) is owned by the caller as the Laplacian is.
torch::Tensor cheb_conv_upsampled(const torch::Tensor& x, const torch::Tensor& weight,
                                  const torch::Tensor& bias, const SparseOperator& up,
                                  const SparseOperator& laplacian, ChebActivation activation);

// mesh_pool(cheb_conv(x, ...), down) as one node for a down-sampling that selects vertices:
// the convolution's output (and its dense products) on the selected rows only; returns
// (B, selection.rows.size(), C_out). `selection` is owned by the caller.
torch::Tensor cheb_conv_selected(const torch::Tensor& x, const torch::Tensor& weight,
                                 const torch::Tensor& bias, const SparseOperator& laplacian,
                                 const VertexSelection& selection, ChebActivation activation,
                                 bool check_finite = true);

}  // namespace arapd::learn
