#include "learn/common/variant.h"

#include "geometry/core/error.h"

namespace arapd::learn {

namespace {
constexpr std::pair<const char*, Variant> kVariants[] = {{"ARAPDiffusion", Variant::kArapDiffusion},
                                                         {"NoReg", Variant::kNoReg},
                                                         {"NoDeReg", Variant::kNoDeReg},
                                                         {"NoLaReg", Variant::kNoLaReg},
                                                         {"AlterDiff", Variant::kAlterDiff},
                                                         {"ARAPReg", Variant::kArapReg}};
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
  }
  return config;
}

}  // namespace arapd::learn
