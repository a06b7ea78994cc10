#include "learn/stages/stage_one.h"

#include <gtest/gtest.h>

#include <limits>
#include <stdexcept>
#include <string>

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

}  // namespace
}  // namespace arapd::learn
