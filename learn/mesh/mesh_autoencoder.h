#pragma once
// The mesh autoencoder of Stage I (paper section "Stage I: Pretraining": the ARAPReg
// architecture for consistent meshes). Encoder: per level a Chebyshev convolution (K terms),
// ELU and COMA down-sampling, then a linear map to the latent z (d). Decoder mirrored: a linear
// map to the coarsest level, then per level up-sampling, Chebyshev convolution and ELU, and a
// last Chebyshev convolution to 3 coordinates. The "mlp" architecture replaces both by fully
// connected layers on the flattened vertices (small tests).
//
// Inputs and outputs are raw vertex positions (B, n, 3) in the data's units; the per-vertex
// mean/std normalization of the training set is applied inside (buffers "mean" and "std", saved
// with the module) so a checkpoint is self-contained.
//
// config.kernel picks how the Chebyshev architecture runs: "fused" (on the CPU) keeps features
// batch-major (B, n, C) through one hand-written autograd node per convolution (with its ELU)
// and per pooling (cheb_conv.h, mesh_pool.h); "reference" runs ChebConvImpl::forward's LibTorch
// ops node-major. Both read the same parameters.

#include <vector>

#include <torch/torch.h>

#include "learn/common/config.h"
#include "learn/common/tensor_convert.h"
#include "learn/mesh/cheb_conv.h"
#include "learn/mesh/mesh_hierarchy.h"

namespace arapd::learn {

// One Chebyshev spectral graph convolution (Defferrard et al. 2016, eq. 4-5):
// y = sum_{k<K} T_k(L~) x W_k + b with T_0 = I, T_1 = L~, T_k = 2 L~ T_{k-1} - T_{k-2}.
// Works in node-major layout: x is (n, B, C_in), the result (n, B, C_out); L~ is the (n, n)
// chebyshev_laplacian as a SparseOperator.
class ChebConvImpl : public torch::nn::Module {
 public:
  ChebConvImpl(int in_channels, int out_channels, int K);
  torch::Tensor forward(const torch::Tensor& x, const SparseOperator& laplacian);

  int K() const { return K_; }
  torch::Tensor weight;  // (K, C_in, C_out)
  torch::Tensor bias;    // (C_out)

 private:
  int K_;
};
TORCH_MODULE(ChebConv);

class MeshAutoencoderImpl : public torch::nn::Module {
 public:
  // `mean` and `std` are (n, 3): the training set's per-vertex statistics. The hierarchy must
  // have config.pooling.size() levels (the "mlp" architecture uses only its level 0 size).
  MeshAutoencoderImpl(const AutoencoderConfig& config, const MeshHierarchy& hierarchy,
                      const torch::Tensor& mean, const torch::Tensor& std,
                      const torch::Device& device);

  // vertices (B, n, 3) -> z (B, d); the mean code of a variational encoder.
  torch::Tensor encode(const torch::Tensor& vertices);
  // Variational encoder (config.variational, the ARAPReg baseline): {mean, log-variance}, each
  // (B, d), of q(z | S). The log-variance head reads the same features as the mean head.
  std::pair<torch::Tensor, torch::Tensor> encode_distribution(const torch::Tensor& vertices);
  // z (B, d) -> vertices (B, n, 3)
  torch::Tensor decode(const torch::Tensor& z);
  torch::Tensor forward(const torch::Tensor& vertices) { return decode(encode(vertices)); }

  int latent_dim() const { return config_.latent_dim; }
  bool variational() const { return config_.variational; }
  std::int64_t num_vertices() const { return num_vertices_; }

 private:
  AutoencoderConfig config_;
  std::int64_t num_vertices_;
  torch::Tensor mean_, std_;  // buffers (n, 3)
  // Chebyshev architecture: sparse operators on the module's device (not parameters/buffers:
  // the checkpoint stores the hierarchy itself).
  std::vector<SparseOperator> laplacians_, down_, up_;
  std::vector<std::int64_t> level_sizes_;
  std::vector<ChebConv> encoder_convs_, decoder_convs_;
  bool fused_ = false;  // config.kernel == kFused on a CPU device
  // The fused kernel's down-samplings as vertex selections (each level's encoder convolution
  // then runs on the kept rows only); nullopt where a down matrix is not a selection.
  std::vector<std::optional<VertexSelection>> selections_;
  torch::nn::Linear encoder_fc_{nullptr}, decoder_fc_{nullptr};
  torch::nn::Linear logvar_fc_{nullptr};  // variational only: features -> log-variance
  torch::Tensor features(const torch::Tensor& vertices);  // what the mean head reads
  // MLP architecture.
  torch::nn::Sequential mlp_encoder_{nullptr}, mlp_decoder_{nullptr};
};
TORCH_MODULE(MeshAutoencoder);

// Per-vertex reconstruction loss of config.loss between (B, n, 3) tensors, one value per shape
// (B): "l1" the mean of |x - y| over vertices and coordinates, "l2" the mean over vertices of
// ||x_i - y_i||^2. Unreduced over the batch; the training loop reduces.
torch::Tensor reconstruction_loss(const torch::Tensor& prediction, const torch::Tensor& target,
                                  ReconstructionLoss loss);

// KL(N(mean, exp(logvar)) || N(0, I)) per shape (B): 0.5 sum_d (mean^2 + exp(logvar) - 1 -
// logvar).
torch::Tensor kl_divergence(const torch::Tensor& mean, const torch::Tensor& logvar);

// The per-vertex (n, 3) mean and std of training shapes (S, n, 3); std is floored at 1e-3 of its
// mean over the template so a vertex that never moves does not divide by zero.
std::pair<torch::Tensor, torch::Tensor> vertex_statistics(const torch::Tensor& shapes);

}  // namespace arapd::learn
