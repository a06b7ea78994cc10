#include "learn/common/variant.h"

#include <algorithm>
#include <string>

#include "geometry/core/error.h"

namespace arapd::learn {

namespace {
constexpr std::pair<const char*, Variant> kVariants[] = {{"ARAPDiffusion", Variant::kArapDiffusion},
                                                         {"NoReg", Variant::kNoReg},
                                                         {"NoDeReg", Variant::kNoDeReg},
                                                         {"NoLaReg", Variant::kNoLaReg},
                                                         {"AlterDiff", Variant::kAlterDiff},
                                                         {"ARAPReg", Variant::kArapReg},
                                                         {"SALD", Variant::kSald},
                                                         {"GenCorres", Variant::kGenCorres}};
}  // namespace

Variant parse_variant(std::string_view name) {
  std::string names;
  for (const auto& [text, variant] : kVariants) {
    if (name == text) return variant;
    names += names.empty() ? text : std::string(", ") + text;
  }
  throw geometry::InputError("--variant: unknown variant '" + std::string(name) +
                             "' (expected one of " + names + ")");
}

const char* variant_name(Variant variant) {
  for (const auto& [text, v] : kVariants)
    if (v == variant) return text;
  return "?";
}

Config apply_variant(Config config, Variant variant) {
  StagesConfig& st = config.stages;
  const int rounds = st.rounds;
  const bool implicit = config.autoencoder.architecture == AutoencoderArchitecture::kImplicit;
  if (variant == Variant::kArapReg && implicit)
    throw geometry::InputError(
        "--variant ARAPReg: a baseline of the mesh path (a VAE with ARAPReg's regularizer); the "
        "implicit path's baselines are SALD and GenCorres. Implicit runs take --variant NoReg, "
        "NoDeReg, NoLaReg, AlterDiff, SALD or GenCorres");
  if ((variant == Variant::kSald || variant == Variant::kGenCorres) && !implicit)
    throw geometry::InputError(std::string("--variant ") + variant_name(variant) +
                               ": a baseline of the implicit path (autoencoder.architecture = "
                               "\"implicit\", point collections); mesh runs take --variant NoReg, "
                               "NoDeReg, NoLaReg, AlterDiff or ARAPReg");
  switch (variant) {
    case Variant::kArapDiffusion:
      break;
    case Variant::kNoReg:
      config.autoencoder.epochs += rounds * st.autoencoder_epochs;
      config.diffusion.epochs += rounds * st.diffusion_epochs;
      st.rounds = 0;
      break;
    case Variant::kNoDeReg:
      st.decoder_regularizer = false;
      break;
    case Variant::kNoLaReg:
      st.latent_weighting = false;
      break;
    case Variant::kAlterDiff:
      config.diffusion.generator = Generator::kRectifiedFlow;
      break;
    case Variant::kArapReg:
      config.autoencoder.variational = true;
      config.autoencoder.epochs += rounds * st.autoencoder_epochs;
      if (config.autoencoder.arap_weight == 0) config.autoencoder.arap_weight = kArapRegWeight;
      config.diffusion.generator = Generator::kPrior;
      st.rounds = 0;
      break;
    case Variant::kSald:
    case Variant::kGenCorres:
      config.autoencoder.variational = true;
      config.implicit.loss = ImplicitLoss::kSald;
      config.autoencoder.epochs += rounds * st.autoencoder_epochs;
      if (variant == Variant::kGenCorres) {
        if (config.autoencoder.arap_weight == 0) config.autoencoder.arap_weight = kGenCorresWeight;
        config.autoencoder.arap_epochs = std::max(1, rounds * st.autoencoder_epochs);
      }
      config.diffusion.generator = Generator::kPrior;
      st.rounds = 0;
      break;
  }
  return config;
}

}  // namespace arapd::learn
