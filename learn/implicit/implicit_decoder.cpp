#include "learn/implicit/implicit_decoder.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace arapd::learn {

ImplicitDecoderImpl::ImplicitDecoderImpl(const ImplicitDecoderOptions& options)
    : options_(options) {
  if (options.latent_dim < 1 || options.width < 1 || options.layers < 1 || options.skip < 0 ||
      options.skip >= options.layers || !(options.init_radius > 0) ||
      options.init_centre.size() != 3)
    throw std::invalid_argument(
        "ImplicitDecoder: needs latent_dim, width, layers >= 1, 0 <= skip < layers, "
        "init_radius > 0 and a 3-D init_centre");
  const int input = 3 + options.latent_dim;
  const double pi = std::acos(-1.0);
  torch::NoGradGuard no_grad;
  for (int l = 0; l < options.layers; ++l) {
    int in = l == 0 ? input : options.width;
    if (options.skip > 0 && l == options.skip) in += input;
    torch::nn::Linear layer(in, options.width);
    // SAL's geometric initialization: N(0, 2 / width) weights, zero biases; the latent columns
    // of the first layer and of the skip input start at zero, so g starts the same for every z.
    torch::nn::init::normal_(layer->weight, 0.0, std::sqrt(2.0) / std::sqrt(double(options.width)));
    torch::nn::init::zeros_(layer->bias);
    if (l == 0) layer->weight.narrow(1, 3, options.latent_dim).zero_();
    if (options.skip > 0 && l == options.skip)
      layer->weight.narrow(1, options.width + 3, options.latent_dim).zero_();
    hidden_.push_back(register_module("hidden" + std::to_string(l), layer));
  }
  out_ = register_module("out", torch::nn::Linear(options.width, 1));
  torch::nn::init::normal_(out_->weight, std::sqrt(pi) / std::sqrt(double(options.width)), 1e-4);
  torch::nn::init::constant_(out_->bias, -options.init_radius);
  centre_ = register_buffer("centre",
                            torch::tensor(options.init_centre, torch::kDouble).to(torch::kFloat));
}

torch::Tensor ImplicitDecoderImpl::forward(const torch::Tensor& x, const torch::Tensor& z) {
  TORCH_CHECK(x.dim() == 3 && x.size(2) == 3, "ImplicitDecoder: x must be (B, Q, 3), got ",
              x.sizes());
  TORCH_CHECK(z.dim() == 2 && z.size(0) == x.size(0) && z.size(1) == options_.latent_dim,
              "ImplicitDecoder: z must be (B, ", options_.latent_dim, ") for x ", x.sizes(),
              ", got ", z.sizes());
  const torch::Tensor input =
      torch::cat({x - centre_, z.unsqueeze(1).expand({-1, x.size(1), -1})}, 2);
  // The skip concatenation is scaled by 1/sqrt(2) (DeepSDF) so its variance stays that of a layer.
  torch::Tensor h = input;
  for (int l = 0; l < options_.layers; ++l) {
    if (options_.skip > 0 && l == options_.skip) h = torch::cat({h, input}, 2) / std::sqrt(2.0);
    h = torch::nn::functional::softplus(hidden_[std::size_t(l)]->forward(h),
                                        torch::nn::functional::SoftplusFuncOptions().beta(100));
  }
  return out_->forward(h).squeeze(2);
}

PackedDecoder ImplicitDecoderImpl::pack(const torch::Tensor& z) const {
  torch::NoGradGuard no_grad;
  const auto as_double = [](const torch::Tensor& t) {
    return t.detach().to(torch::kCPU, torch::kDouble).contiguous();
  };
  const auto to_vector = [](const torch::Tensor& t) {
    const torch::Tensor f = t.to(torch::kFloat).contiguous();
    return std::vector<float>(f.data_ptr<float>(), f.data_ptr<float>() + f.numel());
  };
  const torch::Tensor code = as_double(z).reshape({-1});
  TORCH_CHECK(code.numel() == options_.latent_dim, "ImplicitDecoder::pack: z has ", code.numel(),
              " entries, latent_dim is ", options_.latent_dim);
  const torch::Tensor centre = as_double(centre_);
  const int w = options_.width;
  PackedDecoder p;
  p.width = w;
  p.layers = options_.layers;
  p.skip = options_.skip;
  p.weight.resize(std::size_t(options_.layers));
  p.bias.resize(std::size_t(options_.layers));
  const double root2 = std::sqrt(2.0);
  for (int l = 0; l < options_.layers; ++l) {
    const torch::Tensor W = as_double(hidden_[std::size_t(l)]->weight);
    const torch::Tensor b = as_double(hidden_[std::size_t(l)]->bias);
    if (l == 0) {
      // pre = W_x (x - c) + W_z z + b.
      const torch::Tensor Wx = W.narrow(1, 0, 3);
      p.first_x = to_vector(Wx);
      p.first_bias =
          to_vector(b + W.narrow(1, 3, options_.latent_dim).matmul(code) - Wx.matmul(centre));
    } else if (options_.skip > 0 && l == options_.skip) {
      // pre = W [h, x - c, z] / sqrt(2) + b.
      const torch::Tensor Wx = W.narrow(1, w, 3) / root2;
      p.weight[std::size_t(l)] = to_vector(W.narrow(1, 0, w) / root2);
      p.skip_x = to_vector(Wx);
      p.bias[std::size_t(l)] = to_vector(
          b + W.narrow(1, w + 3, options_.latent_dim).matmul(code) / root2 - Wx.matmul(centre));
    } else {
      p.weight[std::size_t(l)] = to_vector(W);
      p.bias[std::size_t(l)] = to_vector(b);
    }
  }
  p.out_weight = to_vector(as_double(out_->weight).reshape({-1}));
  p.out_bias = static_cast<float>(as_double(out_->bias).item<double>());
  return p;
}

torch::Tensor spatial_gradient(const torch::Tensor& g, const torch::Tensor& x) {
  return torch::autograd::grad({g}, {x}, {torch::ones_like(g)}, /*retain_graph=*/true,
                               /*create_graph=*/true)[0];
}

ImplicitLossTerms implicit_loss(const torch::Tensor& surface_values,
                                const torch::Tensor& surface_gradients,
                                const torch::Tensor& normals, const torch::Tensor& sample_gradients,
                                const ImplicitLossWeights& weights) {
  ImplicitLossTerms t;
  t.surface = surface_values.square().mean();
  const torch::Tensor gradients = torch::cat({surface_gradients, sample_gradients}, 1);
  t.eikonal = (gradients.norm(2, 2) - 1.0).square().mean();
  t.normal = normals.defined() ? (surface_gradients - normals).square().sum(2).mean()
                               : torch::zeros({}, surface_values.options());
  t.total = weights.surface * t.surface + weights.eikonal * t.eikonal + weights.normal * t.normal;
  t.kl = torch::zeros({}, surface_values.options());
  t.distance = t.kl;
  return t;
}

ImplicitLossTerms sald_loss(const torch::Tensor& values, const torch::Tensor& gradients,
                            const torch::Tensor& distances, const torch::Tensor& distance_gradients,
                            double gradient_weight) {
  ImplicitLossTerms t;
  t.surface = (values.abs() - distances).abs().mean();
  t.eikonal = torch::min((gradients - distance_gradients).abs().sum(2),
                         (gradients + distance_gradients).abs().sum(2))
                  .mean();
  t.normal = torch::zeros({}, values.options());
  t.kl = torch::zeros({}, values.options());
  t.distance = t.kl;
  t.total = t.surface + gradient_weight * t.eikonal;
  return t;
}

namespace {

// The index (B, Q) of the cloud point nearest to each query point.
torch::Tensor nearest_cloud_point(const torch::Tensor& queries, const torch::Tensor& clouds,
                                  const char* caller) {
  TORCH_CHECK(queries.dim() == 3 && clouds.dim() == 3 && queries.size(0) == clouds.size(0) &&
                  queries.size(2) == 3 && clouds.size(2) == 3 && clouds.size(1) > 0,
              caller, ": x (B, Q, 3) and clouds (B, N >= 1, 3), got ", queries.sizes(), " and ",
              clouds.sizes());
  return std::get<1>(torch::cdist(queries, clouds).min(2));
}

torch::Tensor gather_rows(const torch::Tensor& rows, const torch::Tensor& index) {
  return rows.gather(1, index.unsqueeze(2).expand({-1, -1, rows.size(2)}));
}

}  // namespace

std::pair<torch::Tensor, torch::Tensor> cloud_distance(const torch::Tensor& x,
                                                       const torch::Tensor& clouds) {
  torch::NoGradGuard no_grad;
  const torch::Tensor queries = x.detach();
  const torch::Tensor nearest =
      gather_rows(clouds, nearest_cloud_point(queries, clouds, "cloud_distance"));  // (B, Q, 3)
  const torch::Tensor offset = queries - nearest;
  // The distance from the offset itself (cdist's may round differently for near-equal points).
  const torch::Tensor h = offset.norm(2, 2);
  const torch::Tensor gradient = torch::where(
      h.unsqueeze(2) > 0, offset / h.clamp_min(1e-30).unsqueeze(2), torch::zeros_like(offset));
  return {h, gradient};
}

torch::Tensor cloud_plane_distance(const torch::Tensor& x, const torch::Tensor& clouds,
                                   const torch::Tensor& normals) {
  torch::NoGradGuard no_grad;
  const torch::Tensor queries = x.detach();
  const torch::Tensor index = nearest_cloud_point(queries, clouds, "cloud_plane_distance");
  const torch::Tensor offset = queries - gather_rows(clouds, index);
  if (!normals.defined()) return offset.norm(2, 2);
  TORCH_CHECK(normals.sizes() == clouds.sizes(), "cloud_plane_distance: normals ", normals.sizes(),
              " must match the clouds ", clouds.sizes());
  return (offset * gather_rows(normals, index)).sum(2);
}

torch::Tensor off_surface_samples(const torch::Tensor& points, double near_sigma, int far_count,
                                  double low, double high, at::Generator& generator) {
  const auto options = torch::TensorOptions().dtype(points.scalar_type());
  const torch::Tensor near =
      points + near_sigma * torch::randn(points.sizes(), generator, options).to(points.device());
  if (far_count <= 0) return near;
  const torch::Tensor far =
      low + (high - low) *
                torch::rand({points.size(0), far_count, 3}, generator, options).to(points.device());
  return torch::cat({near, far}, 1);
}

}  // namespace arapd::learn
