#pragma once
// Stage I (paper section "Stage I: Pretraining"): a fresh run state and the two training
// phases: autoencoder epochs on the training shapes, then the latent diffusion epochs on
// p_data = {e(S_i)}. Internal to learn/ and its tests; programs use learn/stages/train.h.

#include <cstdint>
#include <functional>
#include <vector>

#include <torch/torch.h>

#include "geometry/core/types.h"
#include "gpu/backend.h"
#include "learn/common/config.h"
#include "learn/diffusion/edm.h"
#include "learn/implicit/implicit_mesh.h"
#include "learn/implicit/implicit_regularizer.h"
#include "learn/stages/run_state.h"

namespace arapd::learn {

// A fresh state: hierarchy from the template, per-vertex statistics from the training shapes
// (S_train, n, 3), weights initialized from config.run.seed. A template too small for every
// pooling level of the config gets the levels it allows (build_mesh_hierarchy_adapted):
// state.config then holds the shortened autoencoder.channels and pooling, and *hierarchy_note
// (when given) says why.
RunState make_stage_one(const Config& config, const geometry::TriMesh& template_mesh,
                        const torch::Tensor& training_shapes,
                        std::vector<std::int64_t> train_indices, const torch::Device& device,
                        std::string* hierarchy_note = nullptr);

// A fresh state of an implicit run (autoencoder.architecture = "implicit") for training point
// clouds (S_train, m, 3): the sampling and meshing box from their bounding box
// (implicit.box_padding), weights initialized from config.run.seed. No hierarchy.
RunState make_stage_one_implicit(const Config& config, const torch::Tensor& training_points,
                                 std::vector<std::int64_t> train_indices,
                                 const torch::Device& device);

// Called after every epoch: (phase, epochs completed, mean loss, items processed, seconds).
// May throw to stop training (TrainingStopped); state is then as after that epoch.
using EpochCallback =
    std::function<void(Phase phase, int epoch, double loss, double items, double seconds)>;

// Runs the autoencoder epochs from state.epoch to config.autoencoder.epochs on the training
// shapes (S_train, n, 3, on state.device). Throws std::runtime_error on a non-finite loss.
void train_autoencoder(RunState& state, const torch::Tensor& training_shapes,
                       const EpochCallback& on_epoch);

// The implicit autoencoder epochs from state.epoch to config.autoencoder.epochs on the training
// clouds points (S_train, m, 3) with their unit normals (same shape, or undefined): per step,
// for each shape of the batch z = e(P), surface points drawn from P, their Gaussian neighbours
// and uniform box samples, and the loss g(p, z)^2 + eikonal + normal terms
// (learn/implicit/implicit_decoder.h implicit_loss; paper section "Stage I: Pretraining": the
// squared algebraic distance), with implicit.distance_weight times the near samples' squared
// distance to their nearest cloud point's tangent plane (cloud_plane_distance) where asked.
// The epoch's mean terms go to state.epoch_surface / eikonal / normal / distance; the callback
// gets the total. Throws std::runtime_error on a non-finite loss.
// A VAE (autoencoder.variational: SALD, GenCorres) trains on reparameterized codes with
// kl_weight * KL beside the data term, and implicit.loss = "sald" takes SALD's term (sald_loss)
// at the near and far samples instead. With autoencoder.arap_weight > 0 (GenCorres) the last
// autoencoder.arap_epochs epochs (all when 0) add arap_weight times ARAPReg's l_reg on
// arap_samples prior codes z ~ N(0, I) per step (implicit_regularizer_step, form kArapReg;
// meshed on `backend`, required then); its epoch mean goes to state.epoch_l_reg.
void train_implicit_autoencoder(RunState& state, const torch::Tensor& points,
                                const torch::Tensor& normals, const EpochCallback& on_epoch,
                                gpu::Backend* backend = nullptr);

// The meshing options of Stages II and III (and GenCorres' Stage I term) for an implicit run:
// its box, the coarse grid of implicit.grid_coarse and implicit.stage_grid_levels halvings.
ImplicitMeshOptions stage_mesh_options(const RunState& state);

// l_reg of an implicit decoder on each row of `codes` (S, d raw codes), one KKT system each
// (learn/implicit/implicit_regularizer.h; a mesh of the code at stage_mesh_options, k =
// regularizer.directions random unit directions from state.generator, all d when 0, delta =
// regularizer.delta), its gradient times weight / S accumulated into the decoder's gradients. A
// code whose system is singular is skipped (counted) and contributes nothing. Throws
// std::runtime_error naming `stage` on a non-finite l_reg.
struct ImplicitRegularizerStep {
  double mean = 0.0;  // mean l_reg over the solved codes (0 when none)
  int solved = 0, skipped = 0;
  double mesh_seconds = 0.0, regularizer_seconds = 0.0;
};
ImplicitRegularizerStep implicit_regularizer_step(RunState& state, gpu::Backend& backend,
                                                  const torch::Tensor& codes,
                                                  ImplicitRegularizerForm form, double weight,
                                                  const char* stage);

// One step's loss terms of that training on the clouds `index` (B, int64, on state.device) of
// points / normals, every random draw from state.generator; Stage II's reconstruction term of
// implicit runs too. Differentiable with respect to the encoder and decoder.
ImplicitLossTerms implicit_batch_loss(RunState& state, const torch::Tensor& points,
                                      const torch::Tensor& normals, const torch::Tensor& index);

// The codes (S, d, CPU float) of shapes (S, n, 3) (point clouds (S, m, 3) for an implicit run)
// under the current encoder, in batches of autoencoder.batch_size, under NoGrad; the encoder's
// train/eval mode is left as it was.
torch::Tensor encode_shapes(RunState& state, const torch::Tensor& shapes);

// Encodes the training shapes into state.codes, measures latent_mean and sigma_data, builds the
// denoiser, its EMA and optimizer, and moves the state to Phase::kDiffusion (epoch 0).
void encode_training_set(RunState& state, const torch::Tensor& training_shapes);

// Runs the latent diffusion epochs from state.epoch to config.diffusion.epochs; then kDone.
void train_diffusion(RunState& state, const EpochCallback& on_epoch);

// Copies every parameter and buffer of `from` into `to` (same architecture): the EMA's start.
void copy_weights(EDMPrecond& to, EDMPrecond& from);

// The denoiser of `config` around a fresh backbone (weights from the current torch seed).
EDMPrecond make_denoiser(const Config& config, double sigma_data, const torch::Device& device);

// Mean per-shape loss terms of a batch under the run's autoencoder: the reconstruction and, for a
// variational encoder, the KL term (0 otherwise). Codes are reparameterized draws for a
// variational encoder in training mode.
struct AutoencoderLoss {
  torch::Tensor reconstruction, kl;  // 0-d
};
AutoencoderLoss autoencoder_loss(RunState& state, const torch::Tensor& batch);

// Which l_reg a latent regularizer term uses (learn/mesh/arap_regularizer.h).
enum class LatentRegularizer {
  kNormalized,  // trace((J^T J + delta I)^-1 J^T Hbar J): ARAPDiffusion's Stage II
  kArapReg,     // sum_i sqrt(lambda_i(J^T Hbar J)): the ARAPReg baseline's Stage I term
};

// Mean l_reg of m(z) over the rows of `codes` (B, d raw codes), differentiable with respect to
// the decoder's weights; J by forward differences of step h (latent units) along all d
// directions (regularizer.directions == 0) or that many random unit vectors per code drawn
// from `generator`; delta = regularizer.delta relative to the mean squared column of J.
// `edges`: directed_edges of the template's 1-ring on the state's device.
torch::Tensor mean_latent_regularizer(RunState& state, const torch::Tensor& edges,
                                      const torch::Tensor& codes, double h, LatentRegularizer form,
                                      at::Generator& generator);

}  // namespace arapd::learn
