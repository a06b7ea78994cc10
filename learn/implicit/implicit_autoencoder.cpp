#include "learn/implicit/implicit_autoencoder.h"

namespace arapd::learn {

PointNet2Options pointnet2_options(const Config& config) {
  const ImplicitConfig& c = config.implicit;
  PointNet2Options o;
  o.levels.clear();
  for (std::size_t l = 0; l < c.centroids.size(); ++l) {
    const int w = c.level_widths[l];
    o.levels.push_back({c.centroids[l], c.radii[l], c.neighbours[l], {w / 2, w / 2, w}});
  }
  const int w = c.global_width;
  o.global_mlp = {w / 4, w / 2, w};
  o.latent_dim = config.autoencoder.latent_dim;
  return o;
}

ImplicitAutoencoderImpl::ImplicitAutoencoderImpl(const Config& config, const torch::Tensor& lo,
                                                 const torch::Tensor& hi)
    : encoder_points_(config.implicit.encoder_points) {
  const torch::Tensor low = lo.to(torch::kCPU, torch::kDouble);
  const torch::Tensor high = hi.to(torch::kCPU, torch::kDouble);
  ImplicitDecoderOptions d;
  d.latent_dim = config.autoencoder.latent_dim;
  d.width = config.implicit.decoder_width;
  d.layers = config.implicit.decoder_layers;
  d.skip = config.implicit.decoder_skip;
  const torch::Tensor centre = 0.5 * (low + high);
  d.init_centre = {centre[0].item<double>(), centre[1].item<double>(), centre[2].item<double>()};
  d.init_radius = std::max(0.25 * (high - low).mean().item<double>(), 1e-6);
  encoder = register_module("encoder", PointNet2Encoder(pointnet2_options(config)));
  decoder = register_module("decoder", ImplicitDecoder(d));
  if (config.autoencoder.variational)
    logvar_head = register_module("logvar_head", torch::nn::Linear(config.implicit.global_width,
                                                                   config.autoencoder.latent_dim));
  box_lo = register_buffer("box_lo", lo.to(torch::kCPU, torch::kFloat).clone());
  box_hi = register_buffer("box_hi", hi.to(torch::kCPU, torch::kFloat).clone());
}

torch::Tensor ImplicitAutoencoderImpl::encoder_input(const torch::Tensor& points) const {
  TORCH_CHECK(points.dim() == 3 && points.size(2) == 3,
              "ImplicitAutoencoder: points must be (B, N, 3), got ", points.sizes());
  if (encoder_points_ == 0) return points;
  TORCH_CHECK(points.size(1) >= encoder_points_, "ImplicitAutoencoder: clouds of ", points.size(1),
              " points, the encoder takes ", encoder_points_);
  return points.narrow(1, 0, encoder_points_);
}

torch::Tensor ImplicitAutoencoderImpl::encode(const torch::Tensor& points) {
  return encoder->forward(encoder_input(points));
}

std::pair<torch::Tensor, torch::Tensor> ImplicitAutoencoderImpl::encode_distribution(
    const torch::Tensor& points) {
  TORCH_CHECK(variational(),
              "ImplicitAutoencoder: encode_distribution needs autoencoder.variational");
  const torch::Tensor f = encoder->features(encoder_input(points));
  return {encoder->head(f), logvar_head->forward(f)};
}

std::pair<torch::Tensor, torch::Tensor> padded_box(const torch::Tensor& points, double padding) {
  const torch::Tensor flat = points.detach().to(torch::kCPU, torch::kDouble).reshape({-1, 3});
  const torch::Tensor lo = std::get<0>(flat.min(0));
  const torch::Tensor hi = std::get<0>(flat.max(0));
  const double grow = padding * (hi - lo).max().item<double>();
  return {(lo - grow).to(torch::kFloat), (hi + grow).to(torch::kFloat)};
}

}  // namespace arapd::learn
