#pragma once
// Backbones F of the latent denoiser (paper section "Stage I": the Diffusion-SDF architecture,
// "multiple layers, each of which consists of an attention, a fully connected layer, and a
// normalization layer"). The EDM preconditioning (learn/diffusion/edm.h) wraps a backbone: it
// receives c_in * x and c_noise and returns F, the network output before c_skip/c_out.
//
// Transformer: the latent (B, d) is split into `tokens` tokens of d / tokens values, each
// projected to `width`; a noise-level token (sinusoidal embedding of c_noise through a 2-layer
// MLP) and optional condition tokens are appended; `depth` pre-norm blocks of multi-head
// self-attention + MLP; a final LayerNorm; the latent tokens are projected back and
// concatenated. The output projection starts at zero, so an untrained denoiser is D = c_skip x.
//
// Conditioning (paper section "Conditional Generation"): forward takes optional condition tokens
// (B, T_c, condition_dim), projected to `width` and attended to like the latent tokens. With
// condition_dim = 0 the model is unconditional and a condition is an error.

#include <vector>

#include <torch/torch.h>

#include "learn/common/config.h"

namespace arapd::learn {

// The sinusoidal embedding of EDM's "positional" noise embedding: (B) -> (B, channels),
// [cos(c_noise * f_j), sin(c_noise * f_j)] with f_j = (1/10000)^(j / (channels/2)).
torch::Tensor noise_embedding(const torch::Tensor& c_noise, int channels);

class AttentionBlockImpl : public torch::nn::Module {
 public:
  AttentionBlockImpl(int width, int heads, int ff_width);
  torch::Tensor forward(const torch::Tensor& x);  // (B, T, width) -> (B, T, width)

 private:
  int heads_;
  torch::nn::LayerNorm norm1_{nullptr}, norm2_{nullptr};
  torch::nn::Linear qkv_{nullptr}, proj_{nullptr}, ff1_{nullptr}, ff2_{nullptr};
};
TORCH_MODULE(AttentionBlock);

class LatentDenoiserImpl : public torch::nn::Module {
 public:
  // latent_dim: d; condition_dim: width of condition tokens (0 = unconditional).
  LatentDenoiserImpl(const DiffusionConfig& config, int latent_dim, int condition_dim = 0);

  // x: (B, d) the preconditioned input c_in * (z + n); c_noise: (B); condition: undefined or
  // (B, T_c, condition_dim). Returns F: (B, d).
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& c_noise,
                        const torch::Tensor& condition = {});

  int latent_dim() const { return latent_dim_; }
  int condition_dim() const { return condition_dim_; }

 private:
  torch::Tensor forward_transformer(const torch::Tensor& x, const torch::Tensor& embedding,
                                    const torch::Tensor& condition);
  torch::Tensor forward_mlp(const torch::Tensor& x, const torch::Tensor& embedding);

  DiffusionConfig config_;
  int latent_dim_, condition_dim_, embedding_channels_;
  torch::nn::Sequential noise_mlp_{nullptr};
  // transformer
  torch::nn::Linear token_in_{nullptr}, token_out_{nullptr}, condition_in_{nullptr};
  torch::Tensor position_;  // (tokens + 1, width) learned positions of latent and noise tokens
  std::vector<AttentionBlock> blocks_;
  torch::nn::LayerNorm final_norm_{nullptr};
  // mlp
  torch::nn::Linear mlp_in_{nullptr}, mlp_out_{nullptr};
  std::vector<torch::nn::Sequential> mlp_layers_;
};
TORCH_MODULE(LatentDenoiser);

}  // namespace arapd::learn
