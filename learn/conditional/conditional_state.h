#pragma once
// The conditional latent model of a run (paper section "Conditional Generation", eq.
// Eq:DM:Loss3): the condition encoder and the EDM-preconditioned conditional denoiser
// D(z + n; sigma, c) as one module, its training state across the data phase and the rounds,
// and its checkpoint. Internal to learn/ and its tests; programs use
// learn/conditional/train_conditional.h and learn/conditional/conditional_model.h.

#include <cstdint>
#include <memory>
#include <string>

#include <torch/torch.h>

#include "learn/common/config.h"
#include "learn/conditional/condition_encoder.h"
#include "learn/diffusion/edm.h"

namespace arapd::learn {

class ConditionalNetImpl : public torch::nn::Module {
 public:
  // The denoiser has [diffusion]'s architecture over autoencoder.latent_dim, with condition
  // tokens of conditional.width; sigma_data is the unconditional run's (the codes are the same).
  ConditionalNetImpl(const Config& config, double sigma_data);
  // views (B, P, 3) -> condition tokens (B, T + 1, width).
  torch::Tensor encode(const torch::Tensor& views) { return encoder->forward(views); }

  ConditionEncoder encoder{nullptr};
  EDMPrecond denoiser{nullptr};
};
TORCH_MODULE(ConditionalNet);

enum class ConditionalPhase : std::int64_t {
  kData = 0,      // conditional.epochs epochs on p_data
  kRounds = 1,    // the rounds of eq. Eq:DM:Loss3
  kFinished = 2,  // every round finished: final.pt
};

struct ConditionalState {
  Config config;  // the run's config with the conditional overrides
  torch::Device device{torch::kCPU};
  ConditionalNet net{nullptr};
  ConditionalNet ema{nullptr};  // EMA of net's weights (diffusion.ema_decay): what samples
  std::unique_ptr<torch::optim::Adam> optimizer;
  at::Generator generator;         // batches, views, noise levels, noise, p_sync^c draws
  torch::Tensor latent_mean;       // (d) the run's: the denoiser runs on codes - latent_mean
  double sigma_data = 0.0;         // the run's EDM sigma_data
  torch::Tensor data_lo, data_hi;  // (3) bounding box of the training shapes (scan checks)
  ConditionalPhase phase = ConditionalPhase::kData;
  int round = 0;          // completed rounds
  int epoch = 0;          // completed epochs of the data phase, or of round `round + 1`
  std::int64_t step = 0;  // optimizer steps
  // Round `round + 1`'s p_sync^c, drawn at its start (defined once drawn): raw codes (M, d), the
  // training view each was conditioned on (M, index into the view table), w(z) and r_deform.
  torch::Tensor synthetic_codes, synthetic_views, synthetic_weights, synthetic_scores;
  double eta = 0.0, sigma_0 = 0.0;  // Stage III's, measured on the run's training codes

  EdmSchedule schedule() const { return EdmSchedule::from_config(config.diffusion, sigma_data); }
};

// A fresh state: weights from config.run.seed, the generator seeded from it.
ConditionalState make_conditional_state(const Config& config, const torch::Tensor& latent_mean,
                                        double sigma_data, const torch::Tensor& data_lo,
                                        const torch::Tensor& data_hi, const torch::Device& device);

// One archive, written atomically. Throws geometry::OutputError when the write fails.
void save_conditional(const std::string& path, ConditionalState& state);
// Reads what save_conditional wrote, for the same architecture fields in `config`. Throws
// geometry::InputError naming the file when it is missing, unreadable or does not match.
ConditionalState load_conditional(const std::string& path, const Config& config,
                                  const torch::Device& device);

// Raw codes (B * per_view, d, CPU float) drawn by `net` for condition views (B, P, 3), per_view
// draws of each view (rows v * per_view .. (v + 1) * per_view - 1: view v; the view is encoded
// once): the Heun sampler (EDM Algorithm 2) with the views' tokens, plus latent_mean. NoGrad;
// steps > 0 overrides diffusion.steps.
torch::Tensor sample_conditional(ConditionalState& state, ConditionalNet& net,
                                 const torch::Tensor& views, at::Generator& generator,
                                 int steps = 0, std::int64_t per_view = 1);

}  // namespace arapd::learn
