// The Table 1 variants as config edits (issue 16 item 3: equal budgets): every variant trains
// the autoencoder and the latent model for as many epochs as ARAPDiffusion does.
#include "learn/common/variant.h"

#include <gtest/gtest.h>

#include "geometry/core/error.h"

namespace arapd::learn {
namespace {

// Epochs of each network over a whole --stage all run of `c`.
int autoencoder_epochs(const Config& c) {
  return c.autoencoder.epochs + c.stages.rounds * c.stages.autoencoder_epochs;
}
int latent_epochs(const Config& c) {
  if (c.diffusion.generator == Generator::kPrior) return 0;
  return c.diffusion.epochs + c.stages.rounds * c.stages.diffusion_epochs;
}

Config method() {
  Config c;
  c.autoencoder.epochs = 100;
  c.diffusion.epochs = 400;
  c.stages.rounds = 4;
  c.stages.autoencoder_epochs = 6;
  c.stages.diffusion_epochs = 20;
  return c;
}

TEST(Variant, EveryVariantTrainsForTheSameEpochs) {
  const Config base = method();
  for (Variant v : {Variant::kArapDiffusion, Variant::kNoReg, Variant::kNoDeReg, Variant::kNoLaReg,
                    Variant::kAlterDiff, Variant::kArapReg}) {
    SCOPED_TRACE(variant_name(v));
    const Config c = apply_variant(base, v);
    EXPECT_EQ(autoencoder_epochs(c), 124);
    if (v != Variant::kArapReg) {
      EXPECT_EQ(latent_epochs(c), 480);
    }
  }
}

TEST(Variant, EachChangesExactlyWhatTheAblationRemoves) {
  const Config base = method();
  Config expected = base;
  EXPECT_EQ(apply_variant(base, Variant::kArapDiffusion), base);

  expected = base;
  expected.stages.rounds = 0;
  expected.autoencoder.epochs = 124;
  expected.diffusion.epochs = 480;
  EXPECT_EQ(apply_variant(base, Variant::kNoReg), expected);

  expected = base;
  expected.stages.decoder_regularizer = false;
  EXPECT_EQ(apply_variant(base, Variant::kNoDeReg), expected);

  expected = base;
  expected.stages.latent_weighting = false;
  EXPECT_EQ(apply_variant(base, Variant::kNoLaReg), expected);

  expected = base;
  expected.diffusion.generator = Generator::kRectifiedFlow;
  EXPECT_EQ(apply_variant(base, Variant::kAlterDiff), expected);

  expected = base;
  expected.autoencoder.variational = true;
  expected.autoencoder.epochs = 124;
  expected.autoencoder.arap_weight = kArapRegWeight;
  expected.diffusion.generator = Generator::kPrior;
  expected.stages.rounds = 0;
  EXPECT_EQ(apply_variant(base, Variant::kArapReg), expected);
  // A weight the config sets is kept.
  Config weighted = base;
  weighted.autoencoder.variational = true;
  weighted.autoencoder.arap_weight = 0.25;
  EXPECT_EQ(apply_variant(weighted, Variant::kArapReg).autoencoder.arap_weight, 0.25);
}

Config implicit_method() {
  Config c = method();
  c.autoencoder.architecture = AutoencoderArchitecture::kImplicit;
  return c;
}

// The implicit path's baselines of Table 2 (issue 19): SALD's VAE with its sign-agnostic term,
// GenCorres' with ARAPReg's l_reg in the epochs the rounds would have used; both with the
// method's autoencoder epochs in all.
TEST(Variant, ImplicitBaselinesAreSaldAndGenCorres) {
  const Config base = implicit_method();
  for (Variant v : {Variant::kArapDiffusion, Variant::kNoReg, Variant::kNoDeReg, Variant::kNoLaReg,
                    Variant::kAlterDiff, Variant::kSald, Variant::kGenCorres}) {
    SCOPED_TRACE(variant_name(v));
    EXPECT_EQ(autoencoder_epochs(apply_variant(base, v)), 124);
  }
  Config expected = base;
  expected.autoencoder.variational = true;
  expected.autoencoder.epochs = 124;
  expected.implicit.loss = ImplicitLoss::kSald;
  expected.diffusion.generator = Generator::kPrior;
  expected.stages.rounds = 0;
  EXPECT_EQ(apply_variant(base, Variant::kSald), expected);

  expected.autoencoder.arap_weight = kGenCorresWeight;
  expected.autoencoder.arap_epochs = 24;  // the rounds' 4 x 6 Stage II epochs, at the end
  EXPECT_EQ(apply_variant(base, Variant::kGenCorres), expected);
  // Without rounds GenCorres still regularizes its last epoch.
  Config no_rounds = base;
  no_rounds.stages.rounds = 0;
  EXPECT_EQ(apply_variant(no_rounds, Variant::kGenCorres).autoencoder.arap_epochs, 1);
}

TEST(Variant, BaselinesOfTheOtherPathAreRefused) {
  const auto refused = [](const Config& c, Variant v, const char* needle) {
    try {
      apply_variant(c, v);
      ADD_FAILURE() << "accepted " << variant_name(v);
    } catch (const geometry::InputError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  refused(implicit_method(), Variant::kArapReg, "SALD and GenCorres");
  refused(method(), Variant::kSald, "baseline of the implicit path");
  refused(method(), Variant::kGenCorres, "baseline of the implicit path");
}

TEST(Variant, NamesRoundTripAndUnknownNamesAreRefused) {
  for (const char* name : {"ARAPDiffusion", "NoReg", "NoDeReg", "NoLaReg", "AlterDiff", "ARAPReg",
                           "SALD", "GenCorres"})
    EXPECT_STREQ(variant_name(parse_variant(name)), name);
  try {
    parse_variant("noreg");
    FAIL() << "accepted a wrong name";
  } catch (const geometry::InputError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("unknown variant 'noreg'"), std::string::npos) << message;
    EXPECT_NE(message.find("NoReg"), std::string::npos) << message;
  }
}

}  // namespace
}  // namespace arapd::learn
