#pragma once
// Where a training run stands, across every stage (paper sections "Stage I: Pretraining",
// "Stage II" and "Stage III"): the networks, their optimizers and EMA, the training codes, the
// run's random stream and counters, and the alternation's Stage III measurements. Saved and
// restored whole by learn/stages/checkpoint.h. Internal to learn/ and its tests; programs use
// learn/stages/train.h.

#include <cstdint>
#include <memory>
#include <vector>

#include <torch/torch.h>

#include "learn/common/config.h"
#include "learn/diffusion/edm.h"
#include "learn/implicit/implicit_autoencoder.h"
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

// The phase's name in log.jsonl and the eval JSON ("autoencoder", ..., "finished").
inline const char* phase_name(Phase phase) {
  switch (phase) {
    case Phase::kAutoencoder:
      return "autoencoder";
    case Phase::kDiffusion:
      return "diffusion";
    case Phase::kDone:
      return "done";
    case Phase::kDecoder:
      return "decoder";
    case Phase::kLatent:
      return "latent";
    case Phase::kFinished:
      return "finished";
  }
  return "?";
}

struct RunState {
  Config config;
  torch::Device device{torch::kCPU};
  MeshHierarchy hierarchy;                  // level 0 = the dataset's template
  std::vector<std::int64_t> train_indices;  // shape indices of the training split
  MeshAutoencoder autoencoder{nullptr};     // mesh runs (hierarchy and autoencoder)
  // Implicit runs (autoencoder.architecture = "implicit"): encoder + decoder + box; the
  // hierarchy and `autoencoder` stay empty. autoencoder_optimizer trains whichever is present.
  ImplicitAutoencoder implicit{nullptr};
  std::unique_ptr<torch::optim::Adam> autoencoder_optimizer;
  EDMPrecond denoiser{nullptr};      // trained weights
  EDMPrecond denoiser_ema{nullptr};  // EMA of denoiser's weights (used for sampling)
  std::unique_ptr<torch::optim::Adam> denoiser_optimizer;
  torch::Tensor codes;        // (S_train, d): e(S_i), float32, CPU
  torch::Tensor latent_mean;  // (d): mean of codes; the denoiser runs on codes - latent_mean
  double sigma_data = 0.0;    // std of the centred codes (EDM's sigma_data)
  at::Generator generator;    // every random draw of training (batches, sigma, noise)
  Phase phase = Phase::kAutoencoder;
  int epoch = 0;             // completed epochs of `phase`
  std::int64_t step = 0;     // optimizer steps of `phase`
  double epoch_l_reg = 0.0;  // Stage I ARAPReg term of the last epoch (for the log; not saved)
  // Implicit Stage I: the last epoch's mean loss terms (for the log; not saved).
  double epoch_surface = 0.0, epoch_eikonal = 0.0, epoch_normal = 0.0;
  double epoch_distance = 0.0;     // implicit.distance_weight's term
  double epoch_kl = 0.0;           // implicit VAE (SALD, GenCorres): mean KL (not saved)
  std::int64_t epoch_skipped = 0;  // GenCorres: prior codes with a singular KKT system

  // The alternation (Stages II and III; learn/stages/alternation.h).
  int round = 0;         // completed rounds
  double sigma_0 = 0.0;  // Stage III: bound of the synthetic term's noise levels (latent units)
  double eta = 0.0;      // Stage III: median r_deform of the training codes (data units)
  torch::Tensor synthetic_codes;    // Stage III pool: (M, d) raw codes from p_sync, CPU
  torch::Tensor synthetic_weights;  // (M) w(z) of the pool
  torch::Tensor synthetic_scores;   // (M) r_deform(z) of the pool

  bool is_implicit() const {
    return config.autoencoder.architecture == AutoencoderArchitecture::kImplicit;
  }
  EdmSchedule schedule() const { return EdmSchedule::from_config(config.diffusion, sigma_data); }
};

}  // namespace arapd::learn
