#include "learn/stages/stage_one.h"

#include <gtest/gtest.h>

#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "learn/learn_fixtures.h"

namespace arapd::learn {
namespace {

TEST(StageOneTraining, NonFiniteLossStopsNamingStepAndTerm) {
  const Config config = testing::tiny_config();
  const torch::Tensor shapes = testing::training_shapes();
  RunState state = make_stage_one(config, testing::small_human().template_mesh, shapes,
                                  testing::small_human().split.train, torch::kCPU);
  {
    torch::NoGradGuard no_grad;
    state.autoencoder->parameters().front().fill_(std::numeric_limits<float>::quiet_NaN());
  }
  try {
    train_autoencoder(state, shapes, {});
    FAIL() << "expected a runtime_error";
  } catch (const std::runtime_error& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("reconstruction (l1)"), std::string::npos) << message;
    EXPECT_NE(message.find("step 0"), std::string::npos) << message;
  }
}

TEST(StageOneTraining, CodesAreCentredBySigmaDataMeasurement) {
  const Config config = testing::tiny_config();
  const torch::Tensor shapes = testing::training_shapes();
  RunState state = make_stage_one(config, testing::small_human().template_mesh, shapes,
                                  testing::small_human().split.train, torch::kCPU);
  encode_training_set(state, shapes);
  EXPECT_EQ(state.codes.size(0), shapes.size(0));
  EXPECT_EQ(state.codes.size(1), config.autoencoder.latent_dim);
  const double expected = (state.codes - state.codes.mean(0)).square().mean().sqrt().item<double>();
  EXPECT_NEAR(state.sigma_data, expected, 1e-12);
  EXPECT_NEAR(state.denoiser->sigma_data(), expected, 1e-6);
  EXPECT_EQ(state.phase, Phase::kDiffusion);
}

// ARAPReg's Stage I term (autoencoder.arap_weight): with a weight that makes it dominate, the
// epochs lower its l_reg on prior codes, so the term reaches the decoder; without it no l_reg
// is measured.
TEST(StageOneTraining, ArapRegTermLowersItsRegularizer) {
  Config config = testing::tiny_config();
  config.autoencoder.variational = true;
  config.autoencoder.epochs = 12;
  const torch::Tensor shapes = testing::training_shapes();
  RunState plain = make_stage_one(config, testing::small_human().template_mesh, shapes,
                                  testing::small_human().split.train, torch::kCPU);
  train_autoencoder(plain, shapes, {});
  EXPECT_EQ(plain.epoch_l_reg, 0.0);

  config.autoencoder.arap_weight = 10.0;
  RunState state = make_stage_one(config, testing::small_human().template_mesh, shapes,
                                  testing::small_human().split.train, torch::kCPU);
  std::vector<double> l_reg;
  train_autoencoder(state, shapes, [&](Phase, int, double, double, double) {
    l_reg.push_back(state.epoch_l_reg);
  });
  ASSERT_EQ(l_reg.size(), 12u);
  EXPECT_GT(l_reg.front(), 0.0);
  // Prior codes are fresh draws every step: compare two-epoch means.
  const double first = (l_reg[0] + l_reg[1]) / 2, last = (l_reg[10] + l_reg[11]) / 2;
  EXPECT_LT(last, 0.7 * first) << "l_reg from " << first << " to " << last;

  // autoencoder.arap_epochs = 2: the term is on in the last two epochs only.
  config.autoencoder.epochs = 4;
  config.autoencoder.arap_epochs = 2;
  RunState late = make_stage_one(config, testing::small_human().template_mesh, shapes,
                                 testing::small_human().split.train, torch::kCPU);
  l_reg.clear();
  train_autoencoder(late, shapes,
                    [&](Phase, int, double, double, double) { l_reg.push_back(late.epoch_l_reg); });
  ASSERT_EQ(l_reg.size(), 4u);
  EXPECT_EQ(l_reg[0], 0.0);
  EXPECT_EQ(l_reg[1], 0.0);
  EXPECT_GT(l_reg[2], 0.0);
  EXPECT_GT(l_reg[3], 0.0);
}

}  // namespace
}  // namespace arapd::learn
