#include "learn/mesh/mesh_autoencoder.h"

#include <cmath>

#include "learn/common/tensor_convert.h"
#include "learn/mesh/cheb_conv.h"
#include "learn/mesh/mesh_pool.h"

namespace arapd::learn {

ChebConvImpl::ChebConvImpl(int in_channels, int out_channels, int K) : K_(K) {
  // Glorot-uniform per term, as torch_geometric's ChebConv initializes its linear maps.
  const double bound = std::sqrt(6.0 / (in_channels + out_channels));
  weight = register_parameter("weight",
                              torch::empty({K, in_channels, out_channels}).uniform_(-bound, bound));
  bias = register_parameter("bias", torch::zeros({out_channels}));
}

torch::Tensor ChebConvImpl::forward(const torch::Tensor& x, const SparseOperator& laplacian) {
  const auto n = x.size(0), batch = x.size(1), c_in = x.size(2);
  // Chebyshev recursion on the (n, B * C_in) matrix, one sparse product per term, and each
  // term's contribution T_k W_k accumulated as it comes: no stacking, whose permuted copies
  // cost more than the products themselves on the CPU.
  torch::Tensor t_prev = x.reshape({n, batch * c_in});
  auto term = [&](const torch::Tensor& t, int k) {
    return torch::mm(t.view({n * batch, c_in}), weight[k]);
  };
  torch::Tensor y = torch::addmm(bias, t_prev.view({n * batch, c_in}), weight[0]);
  if (K_ > 1) {
    torch::Tensor t_cur = laplacian.apply(t_prev);
    y = y + term(t_cur, 1);
    for (int k = 2; k < K_; ++k) {
      torch::Tensor t_next = 2.0 * laplacian.apply(t_cur) - t_prev;
      y = y + term(t_next, k);
      t_prev = t_cur;
      t_cur = t_next;
    }
  }
  return y.view({n, batch, -1});
}

MeshAutoencoderImpl::MeshAutoencoderImpl(const AutoencoderConfig& config,
                                         const MeshHierarchy& hierarchy, const torch::Tensor& mean,
                                         const torch::Tensor& std, const torch::Device& device)
    : config_(config), num_vertices_(hierarchy.num_vertices(0)) {
  TORCH_CHECK(mean.dim() == 2 && mean.size(0) == num_vertices_ && mean.size(1) == 3,
              "mesh autoencoder: mean must be (", num_vertices_, ", 3), got ", mean.sizes());
  TORCH_CHECK(std.sizes() == mean.sizes(), "mesh autoencoder: std must be like mean");
  mean_ = register_buffer("mean", mean.to(torch::kFloat).clone());
  std_ = register_buffer("std", std.to(torch::kFloat).clone());
  const int d = config.latent_dim;
  if (config.architecture == AutoencoderArchitecture::kMlp) {
    const int h = config.mlp_hidden;
    const std::int64_t flat = 3 * num_vertices_;
    mlp_encoder_ = register_module(
        "mlp_encoder",
        torch::nn::Sequential(torch::nn::Linear(flat, h), torch::nn::ELU(), torch::nn::Linear(h, h),
                              torch::nn::ELU(), torch::nn::Linear(h, d)));
    if (config.variational) logvar_fc_ = register_module("logvar_fc", torch::nn::Linear(flat, d));
    mlp_decoder_ = register_module(
        "mlp_decoder",
        torch::nn::Sequential(torch::nn::Linear(d, h), torch::nn::ELU(), torch::nn::Linear(h, h),
                              torch::nn::ELU(), torch::nn::Linear(h, flat)));
  } else {
    const int levels = static_cast<int>(config.channels.size());
    fused_ = config.kernel == AutoencoderKernel::kFused && device.is_cpu();
    TORCH_CHECK(hierarchy.num_levels() == levels, "mesh autoencoder: hierarchy has ",
                hierarchy.num_levels(), " levels, the config's channels ", levels);
    for (int l = 0; l <= levels; ++l) {
      laplacians_.push_back(SparseOperator(hierarchy.laplacians[l], device));
      level_sizes_.push_back(hierarchy.num_vertices(l));
    }
    for (int l = 0; l < levels; ++l) {
      down_.push_back(SparseOperator(hierarchy.down[l], device));
      up_.push_back(SparseOperator(hierarchy.up[l], device));
      selections_.push_back(fused_ ? vertex_selection(down_.back()) : std::nullopt);
    }
    const std::vector<int>& c = config.channels;
    for (int l = 0; l < levels; ++l)
      encoder_convs_.push_back(
          register_module("encoder_conv" + std::to_string(l),
                          ChebConv(l == 0 ? 3 : c[l - 1], c[l], config.cheb_k)));
    const std::int64_t coarse = level_sizes_[levels] * c[levels - 1];
    encoder_fc_ = register_module("encoder_fc", torch::nn::Linear(coarse, d));
    if (config.variational) logvar_fc_ = register_module("logvar_fc", torch::nn::Linear(coarse, d));
    decoder_fc_ = register_module("decoder_fc", torch::nn::Linear(d, coarse));
    // Decoder level l (from coarse to fine) maps c[l] to c[l - 1] on mesh l; a last convolution
    // maps c[0] to the 3 coordinates on the template.
    for (int l = levels - 1; l >= 0; --l)
      decoder_convs_.push_back(
          register_module("decoder_conv" + std::to_string(levels - 1 - l),
                          ChebConv(c[l], l == 0 ? c[0] : c[l - 1], config.cheb_k)));
    decoder_convs_.push_back(
        register_module("decoder_conv" + std::to_string(levels), ChebConv(c[0], 3, config.cheb_k)));
  }
  to(device);
}

// The input of the mean (and log-variance) head: the flattened normalized vertices for "mlp"
// (whose mean head is the whole mlp_encoder), the coarsest level's features for "chebyshev".
torch::Tensor MeshAutoencoderImpl::features(const torch::Tensor& vertices) {
  TORCH_CHECK(vertices.dim() == 3 && vertices.size(1) == num_vertices_ && vertices.size(2) == 3,
              "mesh autoencoder: expected vertices (B, ", num_vertices_, ", 3), got ",
              vertices.sizes());
  const auto batch = vertices.size(0);
  torch::Tensor x = (vertices - mean_) / std_;
  if (mlp_encoder_) return x.reshape({batch, -1});
  if (fused_) {
    for (std::size_t l = 0; l < encoder_convs_.size(); ++l) {
      // The network's input is checked once for finite values; inner features are not (a
      // diverged weight is reported by the training loop's loss check, naming step and term).
      // Down-sampling selects vertices: the convolution runs on the kept ones only.
      const ChebConv& conv = encoder_convs_[l];
      if (selections_[l]) {
        x = cheb_conv_selected(x, conv->weight, conv->bias, laplacians_[l], *selections_[l],
                               ChebActivation::kElu, /*check_finite=*/l == 0);
      } else {
        x = cheb_conv(x, conv->weight, conv->bias, laplacians_[l], ChebActivation::kElu,
                      /*check_finite=*/l == 0);
        x = mesh_pool(x, down_[l]);
      }
    }
    return x.reshape({batch, -1});
  }
  x = x.permute({1, 0, 2});  // node-major (n, B, C)
  for (std::size_t l = 0; l < encoder_convs_.size(); ++l) {
    x = torch::elu(encoder_convs_[l]->forward(x, laplacians_[l]));
    const auto c = x.size(2);
    x = down_[l].apply(x.reshape({x.size(0), -1})).view({level_sizes_[l + 1], batch, c});
  }
  return x.permute({1, 0, 2}).reshape({batch, -1});
}

torch::Tensor MeshAutoencoderImpl::encode(const torch::Tensor& vertices) {
  const torch::Tensor f = features(vertices);
  return mlp_encoder_ ? mlp_encoder_->forward(f) : encoder_fc_->forward(f);
}

std::pair<torch::Tensor, torch::Tensor> MeshAutoencoderImpl::encode_distribution(
    const torch::Tensor& vertices) {
  TORCH_CHECK(logvar_fc_, "mesh autoencoder: encode_distribution needs autoencoder.variational");
  const torch::Tensor f = features(vertices);
  const torch::Tensor mean = mlp_encoder_ ? mlp_encoder_->forward(f) : encoder_fc_->forward(f);
  return {mean, logvar_fc_->forward(f)};
}

torch::Tensor MeshAutoencoderImpl::decode(const torch::Tensor& z) {
  TORCH_CHECK(z.dim() == 2 && z.size(1) == config_.latent_dim,
              "mesh autoencoder: expected latent codes (B, ", config_.latent_dim, "), got ",
              z.sizes());
  const auto batch = z.size(0);
  torch::Tensor x;
  if (mlp_decoder_) {
    x = mlp_decoder_->forward(z).view({batch, num_vertices_, 3});
  } else if (fused_) {
    const int levels = static_cast<int>(down_.size());
    x = decoder_fc_->forward(z).view({batch, level_sizes_[levels], -1});
    for (int i = 0; i < levels; ++i) {
      const int l = levels - 1 - i;  // up-sample from level l + 1 to level l
      x = cheb_conv_upsampled(x, decoder_convs_[i]->weight, decoder_convs_[i]->bias, up_[l],
                              laplacians_[l], ChebActivation::kElu);
    }
    x = cheb_conv(x, decoder_convs_[levels]->weight, decoder_convs_[levels]->bias, laplacians_[0],
                  ChebActivation::kNone, /*check_finite=*/false);
  } else {
    const int levels = static_cast<int>(down_.size());
    x = decoder_fc_->forward(z)
            .view({batch, level_sizes_[levels], -1})
            .permute({1, 0, 2})
            .contiguous();
    for (int i = 0; i < levels; ++i) {
      const int l = levels - 1 - i;  // up-sample from level l + 1 to level l
      const auto c = x.size(2);
      x = up_[l].apply(x.reshape({x.size(0), -1})).view({level_sizes_[l], batch, c});
      x = torch::elu(decoder_convs_[i]->forward(x, laplacians_[l]));
    }
    x = decoder_convs_[levels]->forward(x, laplacians_[0]).permute({1, 0, 2});
  }
  return x * std_ + mean_;
}

torch::Tensor reconstruction_loss(const torch::Tensor& prediction, const torch::Tensor& target,
                                  ReconstructionLoss loss) {
  const torch::Tensor diff = prediction - target;
  if (loss == ReconstructionLoss::kL1) return diff.abs().mean({1, 2});
  return diff.square().sum(2).mean(1);
}

torch::Tensor kl_divergence(const torch::Tensor& mean, const torch::Tensor& logvar) {
  return 0.5 * (mean.square() + logvar.exp() - 1.0 - logvar).sum(1);
}

std::pair<torch::Tensor, torch::Tensor> vertex_statistics(const torch::Tensor& shapes) {
  torch::Tensor mean = shapes.mean(0);
  torch::Tensor std =
      shapes.size(0) > 1 ? shapes.std(0, /*unbiased=*/false) : torch::zeros_like(mean);
  const double floor = std::max(1e-3 * std.mean().item<double>(), 1e-12);
  return {mean, std.clamp_min(floor)};
}

}  // namespace arapd::learn
