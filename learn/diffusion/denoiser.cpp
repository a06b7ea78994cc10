#include "learn/diffusion/denoiser.h"

#include <cmath>

namespace arapd::learn {
namespace {

// Up to this many tokens the CPU attention uses broadcast products instead of batched matmuls.
constexpr std::int64_t kBroadcastAttentionTokens = 32;

}  // namespace

torch::Tensor noise_embedding(const torch::Tensor& c_noise, int channels) {
  const int half = channels / 2;
  torch::Tensor freqs =
      torch::pow(1.0 / 10000.0, torch::arange(half, c_noise.options()) / double(half));
  torch::Tensor angles = c_noise.reshape({-1, 1}) * freqs.reshape({1, -1});
  return torch::cat({torch::cos(angles), torch::sin(angles)}, 1);
}

AttentionBlockImpl::AttentionBlockImpl(int width, int heads, int ff_width) : heads_(heads) {
  norm1_ = register_module("norm1", torch::nn::LayerNorm(torch::nn::LayerNormOptions({width})));
  qkv_ = register_module("qkv", torch::nn::Linear(width, 3 * width));
  proj_ = register_module("proj", torch::nn::Linear(width, width));
  norm2_ = register_module("norm2", torch::nn::LayerNorm(torch::nn::LayerNormOptions({width})));
  ff1_ = register_module("ff1", torch::nn::Linear(width, ff_width));
  ff2_ = register_module("ff2", torch::nn::Linear(ff_width, width));
}

torch::Tensor AttentionBlockImpl::forward(const torch::Tensor& x) {
  const auto batch = x.size(0), tokens = x.size(1), width = x.size(2);
  const auto head_dim = width / heads_;
  // Pre-norm multi-head self-attention (Vaswani et al. 2017, scaled dot product).
  torch::Tensor qkv = qkv_->forward(norm1_->forward(x))
                          .view({batch, tokens, 3, heads_, head_dim})
                          .permute({2, 0, 3, 1, 4});  // (3, B, heads, T, head_dim)
  torch::Tensor q = qkv[0], k = qkv[1], v = qkv[2];
  const double scale = 1.0 / std::sqrt(double(head_dim));
  torch::Tensor mixed;
  if (x.is_cuda() || tokens > kBroadcastAttentionTokens) {
    torch::Tensor attention = torch::softmax(torch::matmul(q, k.transpose(-2, -1)) * scale, -1);
    mixed = torch::matmul(attention, v);
  } else {
    // A handful of tokens: batched 3x3-sized matmuls cost one BLAS call per (batch, head) on the
    // CPU (forward and backward), so broadcast products are several times faster here.
    torch::Tensor attention =
        torch::softmax((q.unsqueeze(3) * k.unsqueeze(2)).sum(-1) * scale, -1);  // (B, h, T, T)
    mixed = (attention.unsqueeze(-1) * v.unsqueeze(2)).sum(3);                  // (B, h, T, hd)
  }
  mixed = mixed.transpose(1, 2).reshape({batch, tokens, width});
  torch::Tensor h = x + proj_->forward(mixed);
  return h + ff2_->forward(torch::gelu(ff1_->forward(norm2_->forward(h))));
}

LatentDenoiserImpl::LatentDenoiserImpl(const DiffusionConfig& config, int latent_dim,
                                       int condition_dim)
    : config_(config), latent_dim_(latent_dim), condition_dim_(condition_dim) {
  const bool transformer = config.architecture == DenoiserArchitecture::kTransformer;
  const int width = transformer ? config.width : config.mlp_hidden;
  embedding_channels_ = std::max(2, width - width % 2);
  noise_mlp_ = register_module(
      "noise_mlp", torch::nn::Sequential(torch::nn::Linear(embedding_channels_, width),
                                         torch::nn::SiLU(), torch::nn::Linear(width, width)));
  if (transformer) {
    TORCH_CHECK(latent_dim % config.tokens == 0, "latent denoiser: tokens (", config.tokens,
                ") must divide latent_dim (", latent_dim, ")");
    const int token_dim = latent_dim / config.tokens;
    token_in_ = register_module("token_in", torch::nn::Linear(token_dim, width));
    position_ = register_parameter("position", 0.02 * torch::randn({config.tokens + 1, width}));
    if (condition_dim > 0)
      condition_in_ = register_module("condition_in", torch::nn::Linear(condition_dim, width));
    for (int b = 0; b < config.depth; ++b)
      blocks_.push_back(register_module("block" + std::to_string(b),
                                        AttentionBlock(width, config.heads, config.ff_width)));
    final_norm_ =
        register_module("final_norm", torch::nn::LayerNorm(torch::nn::LayerNormOptions({width})));
    token_out_ = register_module("token_out", torch::nn::Linear(width, token_dim));
    torch::NoGradGuard no_grad;
    token_out_->weight.zero_();
    token_out_->bias.zero_();
  } else {
    TORCH_CHECK(condition_dim == 0, "latent denoiser: the mlp architecture is unconditional");
    mlp_in_ = register_module("mlp_in", torch::nn::Linear(latent_dim, width));
    for (int l = 0; l < config.mlp_layers; ++l)
      mlp_layers_.push_back(register_module(
          "mlp_layer" + std::to_string(l),
          torch::nn::Sequential(torch::nn::LayerNorm(torch::nn::LayerNormOptions({width})),
                                torch::nn::SiLU(), torch::nn::Linear(width, width))));
    mlp_out_ = register_module("mlp_out", torch::nn::Linear(width, latent_dim));
    torch::NoGradGuard no_grad;
    mlp_out_->weight.zero_();
    mlp_out_->bias.zero_();
  }
}

torch::Tensor LatentDenoiserImpl::forward(const torch::Tensor& x, const torch::Tensor& c_noise,
                                          const torch::Tensor& condition) {
  TORCH_CHECK(x.dim() == 2 && x.size(1) == latent_dim_, "latent denoiser: expected (B, ",
              latent_dim_, "), got ", x.sizes());
  TORCH_CHECK(!condition.defined() || condition_dim_ > 0,
              "latent denoiser: a condition was given to an unconditional model");
  TORCH_CHECK(condition.defined() || condition_dim_ == 0,
              "latent denoiser: a conditional model needs a condition");
  torch::Tensor embedding = noise_mlp_->forward(
      noise_embedding(c_noise.reshape({-1}).to(x.dtype()), embedding_channels_));
  if (token_in_) return forward_transformer(x, embedding, condition);
  return forward_mlp(x, embedding);
}

torch::Tensor LatentDenoiserImpl::forward_transformer(const torch::Tensor& x,
                                                      const torch::Tensor& embedding,
                                                      const torch::Tensor& condition) {
  const auto batch = x.size(0);
  const int tokens = config_.tokens;
  torch::Tensor h = token_in_->forward(x.view({batch, tokens, -1}));
  h = torch::cat({h, embedding.unsqueeze(1)}, 1) + position_.unsqueeze(0);
  if (condition.defined()) h = torch::cat({h, condition_in_->forward(condition)}, 1);
  for (auto& block : blocks_) h = block->forward(h);
  h = final_norm_->forward(h.narrow(1, 0, tokens));
  return token_out_->forward(h).reshape({batch, latent_dim_});
}

torch::Tensor LatentDenoiserImpl::forward_mlp(const torch::Tensor& x,
                                              const torch::Tensor& embedding) {
  torch::Tensor h = mlp_in_->forward(x) + embedding;
  // The noise level enters every residual layer, not only the input.
  for (auto& layer : mlp_layers_) h = h + layer->forward(h + embedding);
  return mlp_out_->forward(h);
}

}  // namespace arapd::learn
