#pragma once
// The shape autoencoder of the implicit path (paper section "Stage I: Pretraining": "we adopt
// PointNet++ as the shape encoder and the GenCorres shape decoder"): z = e(P) from a point cloud
// P by the PointNet++ encoder, and the surface {x : g(x, z) = 0} of the implicit decoder; sizes
// from the config's [implicit] section. The module also holds the box the run samples and
// meshes in (the training points' bounding box, padded), so a checkpoint carries it.

#include <torch/torch.h>

#include "learn/common/config.h"
#include "learn/implicit/implicit_decoder.h"
#include "learn/implicit/pointnet2.h"

namespace arapd::learn {

// The encoder's options from the config: level l's MLP is [w/2, w/2, w] for w =
// implicit.level_widths[l], the global MLP [w/4, w/2, w] for w = implicit.global_width.
PointNet2Options pointnet2_options(const Config& config);

class ImplicitAutoencoderImpl : public torch::nn::Module {
 public:
  // box_lo, box_hi (3): the padded bounding box of the training points (data units). The
  // decoder's geometric initialization is the sphere at the box's centre whose radius is a
  // quarter of the box's mean side (about the unpadded data's extent).
  ImplicitAutoencoderImpl(const Config& config, const torch::Tensor& box_lo,
                          const torch::Tensor& box_hi);

  // points (B, N, 3), N >= the encoder's points -> z (B, d); the encoder sees the first
  // implicit.encoder_points points of each cloud (all when 0). A variational encoder returns
  // the mean of q(z | P).
  torch::Tensor encode(const torch::Tensor& points);
  // The VAE of the SALD and GenCorres baselines (autoencoder.variational): the mean and the
  // log-variance (B, d) each of q(z | P), the log-variance from its own linear map of the
  // encoder's pooled features (as SALD's and ARAPReg's VAE heads).
  std::pair<torch::Tensor, torch::Tensor> encode_distribution(const torch::Tensor& points);
  bool variational() const { return !logvar_head.is_empty(); }
  // g(x, z): x (B, Q, 3), z (B, d) -> (B, Q).
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& z) {
    return decoder->forward(x, z);
  }

  PointNet2Encoder encoder{nullptr};
  ImplicitDecoder decoder{nullptr};
  torch::nn::Linear logvar_head{nullptr};  // variational only
  torch::Tensor box_lo, box_hi;            // buffers (3), float

 private:
  torch::Tensor encoder_input(const torch::Tensor& points) const;
  int encoder_points_ = 0;
};
TORCH_MODULE(ImplicitAutoencoder);

// The padded box of training points (S, N, 3): the bounding box grown on every side by
// `padding` times its largest side. Returns {lo, hi}, each (3) float on CPU.
std::pair<torch::Tensor, torch::Tensor> padded_box(const torch::Tensor& points, double padding);

}  // namespace arapd::learn
