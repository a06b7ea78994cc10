#pragma once
// The paper's Table 1 variants as config edits (paper section 4, "Ablation study"; issue 16:
// equal budgets). `arapd-train --variant NAME` applies one to the config before training, so
// a run of an ablation is the method's config with exactly these changes, written whole into
// RUN/config.toml:
//   ARAPDiffusion  the config as it is
//   NoReg          stages.rounds = 0; Stage I trains autoencoder.epochs + rounds *
//                  stages.autoencoder_epochs and diffusion.epochs + rounds *
//                  stages.diffusion_epochs epochs, the epochs the rounds would have used
//   NoDeReg        stages.decoder_regularizer = false (Stage II keeps its epochs without l_reg)
//   NoLaReg        stages.latent_weighting = false (Stage III without the weighted p_sync term)
//   AlterDiff      diffusion.generator = "rectified_flow"
//   ARAPReg        the baseline as Huang et al. 2021 train it: a VAE (autoencoder.variational)
//                  with ARAPReg's own l_reg on z ~ N(0, I) at every step of its
//                  autoencoder.epochs + rounds * stages.autoencoder_epochs epochs
//                  (autoencoder.arap_weight, kArapRegWeight unless the config sets one), prior
//                  sampling (diffusion.generator = "prior"), no rounds
//   SALD           (implicit path) the baseline as Atzmon and Lipman 2021 train it: a VAE over
//                  the implicit decoder (autoencoder.variational, KL weight kl_weight) with
//                  SALD's sign-agnostic data term (implicit.loss = "sald") for
//                  autoencoder.epochs + rounds * stages.autoencoder_epochs epochs, prior
//                  sampling, no rounds
//   GenCorres      (implicit path) GenCorres' implicit generator (Yang et al. 2024): SALD's VAE,
//                  whose last rounds * stages.autoencoder_epochs epochs (at least 1) add
//                  ARAPReg's l_reg on prior codes through GenCorres' local parameterization
//                  (autoencoder.arap_epochs; learn/implicit/implicit_regularizer.h, form
//                  kArapReg; autoencoder.arap_weight, kGenCorresWeight unless the config sets
//                  one), prior sampling, no rounds. GenCorres first fits the VAE and then
//                  fine-tunes it with the regularizer; the fine-tuning gets the epochs that the
//                  rounds give Stage II in ARAPDiffusion.
// So every variant trains the autoencoder and the latent model for the same number of epochs
// (ARAPReg, SALD and GenCorres have no latent model: their epochs go to the autoencoder).
// ARAPReg is a mesh baseline, SALD and GenCorres implicit ones: apply_variant refuses the other
// path's config.

#include <string>
#include <string_view>

#include "learn/common/config.h"

namespace arapd::learn {

enum class Variant {
  kArapDiffusion,
  kNoReg,
  kNoDeReg,
  kNoLaReg,
  kAlterDiff,
  kArapReg,
  kSald,
  kGenCorres
};

// ARAPReg's l_reg weight when the config leaves autoencoder.arap_weight at 0. Measured at the
// start of training (tiny config on the human family, 3 random directions): l_reg 4.6 against
// an l1 reconstruction of 0.054 m, so 1e-3 starts the term near a tenth of the data term, as
// ARAPReg balances it against the reconstruction rather than letting it dominate.
inline constexpr double kArapRegWeight = 1e-3;
// GenCorres' l_reg weight when the config leaves autoencoder.arap_weight at 0. Measured on
// implicit-demo's human (2048-point clouds, 6 random directions, 65^3 stage grid): ARAPReg's
// implicit l_reg ~0.4 on prior codes against a SALD data term of ~1.1 (distance 0.04 +
// derivative 1.06), so 0.25 puts the term near a tenth of the data term, as kArapRegWeight
// balances the mesh baseline.
inline constexpr double kGenCorresWeight = 0.25;

// "ARAPDiffusion", "NoReg", ... (exact names, as in the paper's Table 1). Throws
// geometry::InputError naming the accepted names.
Variant parse_variant(std::string_view name);
const char* variant_name(Variant variant);

// The config of `variant` built from the method's config (see above). Throws
// geometry::InputError for a baseline of the other path (ARAPReg on an implicit config, SALD or
// GenCorres on a mesh one), naming the variants the config's path takes.
Config apply_variant(Config config, Variant variant);

}  // namespace arapd::learn
