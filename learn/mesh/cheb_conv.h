#pragma once
// The fused Chebyshev convolution of the mesh autoencoder: one autograd node with a hand-written
// forward and backward (cheb_conv_kernels.h) in place of the ~3 K LibTorch ops of the reference
// (ChebConvImpl::forward in mesh_autoencoder.h), with the ELU that follows it folded in.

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

}  // namespace arapd::learn
