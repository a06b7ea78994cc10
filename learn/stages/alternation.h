#pragma once
// The alternation after Stage I (paper sections "Stage II: Shape Decoder Optimization" and
// "Stage III: Latent Diffusion Optimization"; DESIGN.md section 2): `stages.rounds` rounds, each
// Stage II epochs on the autoencoder, then Stage III epochs on the denoiser. Internal to learn/
// and its tests; programs use learn/stages/train.h.
//
// Stage II (eq. Eq:AE:Finetuning; NoDeReg: the same epochs, reconstruction only): per step, a batch
// of training shapes gives the reconstruction (plus KL for a variational encoder) and
// regularizer.samples_per_step codes of the epoch's p_sync pool give weight * mean l_reg(m(z))
// (learn/mesh/arap_regularizer.h; J by forward differences of step fd_step * sigma_data along all d
// or `directions` random unit directions). The pool (samples_per_epoch codes) is drawn from the EMA
// denoiser at the start of each epoch.
//
// Stage III (eq. Eq:DM:Loss2): at the start of a round the training set is re-encoded
// (p_data; latent_mean and sigma_data stay those of Stage I, which the denoiser's
// preconditioning was trained with), eta and sigma_0 are measured (learn/stages/scoring.h); each
// epoch draws synthetic_factor * N codes from p_sync, scores and weights them, and trains on the
// denoising loss of p_data plus the w-weighted loss of the synthetic codes with sigma <= sigma_0.
// NoLaReg (stages.latent_weighting = false) keeps only the p_data term.

#include <functional>

#include <torch/torch.h>

#include "geometry/mesh/adjacency.h"
#include "gpu/backend.h"
#include "learn/implicit/implicit_mesh.h"
#include "learn/stages/run_state.h"

namespace arapd::learn {

// What both stages need beside the state: the training shapes, their connectivity, the kernel
// backend that scores.
struct AlternationData {
  torch::Tensor training_shapes;  // (S_train, n, 3) on the state's device; implicit: the clouds
  geometry::Adjacency adjacency;  // 1-ring of the template (mesh runs)
  torch::Tensor edges;            // directed_edges(adjacency) on the state's device (mesh runs)
  gpu::Backend* backend = nullptr;
  // Implicit runs: the clouds' normals (undefined: none), and the meshes of the training codes
  // under the current decoder, Stage III's deformation sources (made when a Stage III begins,
  // or on its first scoring after a resume; the decoder is fixed during Stage III).
  torch::Tensor training_normals;
  mutable std::vector<ImplicitMesh> training_meshes;
};

// Per-epoch measurements of Stage II / III for the log (paper Fig. "convergence").
struct RoundMeasures {
  double reconstruction = 0.0;  // Stage II: mean reconstruction loss
  double l_reg = 0.0;           // Stage II: mean l_reg over the p_sync codes used
  double mean_weight = 0.0;     // Stage III: mean w(z) of the synthetic pool
  double mean_score = 0.0;      // Stage III: mean r_deform of the synthetic pool
  double data_loss = 0.0;       // Stage III: mean denoising loss on p_data
  double synthetic_loss = 0.0;  // Stage III: mean weighted loss on the synthetic codes
  double sample_seconds = 0.0;  // Stage III: drawing the synthetic codes from p_sync
  double score_seconds = 0.0;   // Stage III: decoding and scoring them (r_deform)
  std::int64_t scored = 0;      // Stage III: codes scored this epoch
  // Implicit runs (issue 19): the cost split and the codes left out.
  double mesh_seconds = 0.0;         // II and III: meshing codes (III: inside score_seconds)
  double regularizer_seconds = 0.0;  // II: derivatives, KKT solves and l_reg's backward
  std::int64_t skipped = 0;          // II: p_sync codes whose KKT system was singular
  std::int64_t gated = 0;            // III: synthetic codes with w = 0 (not genus 0, or no path)
};

using AlternationCallback =
    std::function<void(Phase phase, int epoch, const RoundMeasures&, double items, double seconds)>;

// normals: an implicit run's training normals (or undefined).
AlternationData make_alternation_data(const RunState& state, const torch::Tensor& training_shapes,
                                      gpu::Backend& backend,
                                      const torch::Tensor& training_normals = {});

// Mean l_reg of m(z) over the rows of `codes` (B, d raw codes), differentiable with respect to
// the decoder's weights. Directions: all d (config.directions == 0) or that many random unit
// vectors per code from `generator`.
torch::Tensor mean_regularizer(RunState& state, const AlternationData& data,
                               const torch::Tensor& codes, at::Generator& generator);

// Stage II epochs from state.epoch to stages.autoencoder_epochs (phase kDecoder). Implicit runs
// (issue 19): the reconstruction term is Stage I's implicit loss, and l_reg of each p_sync code
// is GenCorres' (learn/implicit/implicit_regularizer.h) at its mesh on the stage grid
// (implicit.stage_grid_levels); a code whose KKT system is singular is skipped and counted.
void train_decoder_stage(RunState& state, const AlternationData& data,
                         const AlternationCallback& on_epoch);

// Starts Stage III of a round: re-encodes p_data, measures eta and sigma_0 (implicit runs: eta
// over the training codes the genus gate passes, 0 for NoLaReg or when none passes, which leaves
// the round's Stage III without its synthetic term) (phase kLatent,
// epoch 0); with stages.ema = "restart" the EMA is re-seeded with the live denoiser.
void begin_latent_stage(RunState& state, const AlternationData& data);

// The EMA decay of Stage III's steps: diffusion.ema_decay ("carry"), or for "restart"
// min(ema_decay, 1 - 10 / S) for a stage of S optimizer steps (S = diffusion_epochs * repeats *
// ceil(training_codes / batch_size), at least 20), an average over about its last tenth.
double latent_stage_ema_decay(const Config& config, std::int64_t training_codes);

// r_deform of raw codes (M, d): decode, closest training codes in latent space, scores.
// exclude_self when `codes` are the training codes themselves. Implicit runs: the scores of
// learn/implicit/implicit_scoring.h (GenCorres' path from the closest training code's mesh),
// +infinity for a code the genus gate or a failed path leaves out (w = 0), counted in *gated.
std::vector<float> score_codes(RunState& state, const AlternationData& data,
                               const torch::Tensor& codes, bool exclude_self,
                               std::int64_t* gated = nullptr, double* mesh_seconds = nullptr);

// Decodes raw codes (M, d) under NoGrad in eval mode: (M, n, 3) float on the CPU.
torch::Tensor decode_codes(RunState& state, const torch::Tensor& codes);

// Stage III epochs from state.epoch to stages.diffusion_epochs (phase kLatent).
void train_latent_stage(RunState& state, const AlternationData& data,
                        const AlternationCallback& on_epoch);

}  // namespace arapd::learn
