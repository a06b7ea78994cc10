#pragma once
// Stage I (paper section "Stage I: Pretraining"): the training state, its checkpoint, and the
// two training phases: autoencoder epochs on the training shapes, then the latent diffusion
// epochs on p_data = {e(S_i)}. Internal to learn/ and its tests; programs use learn/stages/train.h.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "learn/common/config.h"
#include "learn/diffusion/edm.h"
#include "learn/mesh/mesh_autoencoder.h"
#include "learn/mesh/mesh_hierarchy.h"

namespace arapd::learn {

// Where a run stands. Epochs count completed epochs of the current phase.
enum class Phase : std::int64_t {
  kAutoencoder = 0,  // autoencoder epochs (codes and denoiser not yet meaningful)
  kDiffusion = 1,    // codes encoded, latent diffusion epochs
  kDone = 2,         // Stage I finished
  kDecoder = 3,      // Stage II epochs of round `round + 1` (learn/stages/alternation.h)
  kLatent = 4,       // Stage III epochs of round `round + 1`
  kFinished = 5,     // every round of the alternation finished
};

struct StageOneState {
  Config config;
  torch::Device device{torch::kCPU};
  MeshHierarchy hierarchy;                  // level 0 = the dataset's template
  std::vector<std::int64_t> train_indices;  // shape indices of the training split
  MeshAutoencoder autoencoder{nullptr};
  std::unique_ptr<torch::optim::Adam> autoencoder_optimizer;
  EDMPrecond denoiser{nullptr};      // trained weights
  EDMPrecond denoiser_ema{nullptr};  // EMA of denoiser's weights (used for sampling)
  std::unique_ptr<torch::optim::Adam> denoiser_optimizer;
  torch::Tensor codes;        // (S_train, d): e(S_i), float32, CPU
  torch::Tensor latent_mean;  // (d): mean of codes; the denoiser runs on codes - latent_mean
  double sigma_data = 0.0;    // std of the centred codes (EDM's sigma_data)
  at::Generator generator;    // every random draw of training (batches, sigma, noise)
  Phase phase = Phase::kAutoencoder;
  int epoch = 0;          // completed epochs of `phase`
  std::int64_t step = 0;  // optimizer steps of `phase`

  // The alternation (Stages II and III; learn/stages/alternation.h).
  int round = 0;         // completed rounds
  double sigma_0 = 0.0;  // Stage III: bound of the synthetic term's noise levels (latent units)
  double eta = 0.0;      // Stage III: median r_deform of the training codes (data units)
  torch::Tensor synthetic_codes;    // Stage III pool: (M, d) raw codes from p_sync, CPU
  torch::Tensor synthetic_weights;  // (M) w(z) of the pool
  torch::Tensor synthetic_scores;   // (M) r_deform(z) of the pool

  EdmSchedule schedule() const { return EdmSchedule::from_config(config.diffusion, sigma_data); }
};

// A fresh state: hierarchy from the template, per-vertex statistics from the training shapes
// (S_train, n, 3), weights initialized from config.run.seed.
StageOneState make_stage_one(const Config& config, const geometry::TriMesh& template_mesh,
                             const torch::Tensor& training_shapes,
                             std::vector<std::int64_t> train_indices, const torch::Device& device);

// Checkpoint I/O: one archive written to `path` atomically (temporary name, then rename).
void save_checkpoint(const std::string& path, StageOneState& state);
// Reads a checkpoint written by save_checkpoint with the same architecture fields in `config`.
// Throws geometry::InputError naming the file when it is missing or unreadable.
StageOneState load_checkpoint(const std::string& path, const Config& config,
                              const torch::Device& device);

// Called after every epoch: (phase, epochs completed, mean loss, items processed, seconds).
// May throw to stop training (TrainingStopped); state is then as after that epoch.
using EpochCallback =
    std::function<void(Phase phase, int epoch, double loss, double items, double seconds)>;

// Runs the autoencoder epochs from state.epoch to config.autoencoder.epochs on the training
// shapes (S_train, n, 3, on state.device). Throws std::runtime_error on a non-finite loss.
void train_autoencoder(StageOneState& state, const torch::Tensor& training_shapes,
                       const EpochCallback& on_epoch);

// The codes (S, d, CPU float) of shapes (S, n, 3) under the current encoder, in batches of
// autoencoder.batch_size, under NoGrad; the encoder's train/eval mode is left as it was.
torch::Tensor encode_shapes(StageOneState& state, const torch::Tensor& shapes);

// Encodes the training shapes into state.codes, measures latent_mean and sigma_data, builds the
// denoiser, its EMA and optimizer, and moves the state to Phase::kDiffusion (epoch 0).
void encode_training_set(StageOneState& state, const torch::Tensor& training_shapes);

// Runs the latent diffusion epochs from state.epoch to config.diffusion.epochs; then kDone.
void train_diffusion(StageOneState& state, const EpochCallback& on_epoch);

// The denoiser of `config` around a fresh backbone (weights from the current torch seed).
EDMPrecond make_denoiser(const Config& config, double sigma_data, const torch::Device& device);

// `count` raw latent codes (count, d, CPU float) from the run's generator: the EMA denoiser
// through EDM's Heun sampler or rectified flow's Euler steps (`steps` > 0 overrides the config's
// step count), plus latent_mean; or z ~ N(0, I) for the "prior" generator. Random numbers from
// `generator`.
torch::Tensor draw_codes(StageOneState& state, std::int64_t count, int steps,
                         at::Generator& generator);

// Mean per-shape loss terms of a batch under the run's autoencoder: the reconstruction and, for a
// variational encoder, the KL term (0 otherwise). Codes are reparameterized draws for a
// variational encoder in training mode.
struct AutoencoderLoss {
  torch::Tensor reconstruction, kl;  // 0-d
};
AutoencoderLoss autoencoder_loss(StageOneState& state, const torch::Tensor& batch);

// Shared by the training loops: Adam over a module's parameters, its learning rate, and the
// error for a non-finite loss (naming the stage, term, step and epoch).
void set_learning_rate(torch::optim::Adam& optimizer, double lr);
void check_finite(double value, const char* stage, const char* term, std::int64_t step, int epoch);
void update_ema(EDMPrecond& ema, EDMPrecond& model, double decay, std::int64_t step);
// The unreduced (B, d) denoising loss of the run's generator (EDM or rectified flow) for
// centred codes z; `sigma_max` bounds the noise levels (Stage III's sigma_0; infinity: none).
torch::Tensor denoising_loss(StageOneState& state, const torch::Tensor& z, double sigma_max);

}  // namespace arapd::learn
