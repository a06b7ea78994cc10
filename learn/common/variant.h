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
// So every variant trains the autoencoder and the latent model for the same number of epochs
// (ARAPReg has no latent model: its epochs go to the autoencoder).

#include <string>
#include <string_view>

#include "learn/common/config.h"

namespace arapd::learn {

enum class Variant { kArapDiffusion, kNoReg, kNoDeReg, kNoLaReg, kAlterDiff, kArapReg };

// ARAPReg's l_reg weight when the config leaves autoencoder.arap_weight at 0. Measured at the
// start of training (tiny config on the human family, 3 random directions): l_reg 4.6 against
// an l1 reconstruction of 0.054 m, so 1e-3 starts the term near a tenth of the data term, as
// ARAPReg balances it against the reconstruction rather than letting it dominate.
inline constexpr double kArapRegWeight = 1e-3;

// "ARAPDiffusion", "NoReg", ... (exact names, as in the paper's Table 1). Throws
// geometry::InputError naming the accepted names.
Variant parse_variant(std::string_view name);
const char* variant_name(Variant variant);

// The config of `variant` built from the method's config (see above).
Config apply_variant(Config config, Variant variant);

}  // namespace arapd::learn
