#include "learn/stages/stage_one.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "geometry/core/error.h"

#include "learn/common/tensor_convert.h"
#include "learn/learn_fixtures.h"

namespace arapd::learn {
namespace {

Config tiny_config() {
  return read_config(testing::source_path("configs/tiny.toml"));
}

torch::Tensor training_shapes() {
  const geometry::ShapeCollection& data = testing::small_human();
  return to_tensor(data.shapes, data.split.train, torch::kCPU);
}

void expect_same_tensors(const std::vector<torch::Tensor>& a, const std::vector<torch::Tensor>& b,
                         const char* what) {
  ASSERT_EQ(a.size(), b.size()) << what;
  for (std::size_t i = 0; i < a.size(); ++i)
    EXPECT_TRUE(torch::equal(a[i], b[i])) << what << " tensor " << i;
}

void expect_same_state(StageOneState& a, StageOneState& b) {
  expect_same_tensors(a.autoencoder->parameters(), b.autoencoder->parameters(), "autoencoder");
  expect_same_tensors(a.autoencoder->buffers(), b.autoencoder->buffers(), "autoencoder buffers");
  expect_same_tensors(a.denoiser->parameters(), b.denoiser->parameters(), "denoiser");
  expect_same_tensors(a.denoiser_ema->parameters(), b.denoiser_ema->parameters(), "ema");
  expect_same_tensors(a.denoiser->buffers(), b.denoiser->buffers(), "denoiser buffers");
  EXPECT_TRUE(torch::equal(a.codes, b.codes));
  EXPECT_TRUE(torch::equal(a.latent_mean, b.latent_mean));
  EXPECT_EQ(a.sigma_data, b.sigma_data);
  EXPECT_EQ(a.phase, b.phase);
  EXPECT_EQ(a.epoch, b.epoch);
  EXPECT_EQ(a.step, b.step);
  EXPECT_TRUE(torch::equal(a.generator.get_state(), b.generator.get_state()));
  EXPECT_EQ(a.train_indices, b.train_indices);
}

TEST(StageOneCheckpoint, RoundTripIsExactAndTrainingContinuesIdentically) {
  torch::set_num_threads(2);
  const Config config = tiny_config();
  const torch::Tensor shapes = training_shapes();
  StageOneState state = make_stage_one(config, testing::small_human().template_mesh, shapes,
                                       testing::small_human().split.train, torch::kCPU);
  Config one_epoch = config;
  one_epoch.autoencoder.epochs = 1;
  state.config = one_epoch;
  train_autoencoder(state, shapes, {});
  encode_training_set(state, shapes);
  state.config.diffusion.epochs = 1;
  train_diffusion(state, {});
  const std::filesystem::path dir = testing::fresh_folder();
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "a.pt").string();
  save_checkpoint(path, state);
  // Written under a temporary name and renamed: the folder holds the checkpoint alone.
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(dir),
                          std::filesystem::directory_iterator()),
            1);
  StageOneState loaded = load_checkpoint(path, state.config, torch::kCPU);
  expect_same_state(state, loaded);
  // Adam moments came back too: one more diffusion epoch from each gives identical weights.
  for (StageOneState* s : {&state, &loaded}) {
    s->config.diffusion.epochs = 2;
    s->phase = Phase::kDiffusion;
    train_diffusion(*s, {});
  }
  expect_same_state(state, loaded);
  // Stage I's hierarchy and template come back exactly.
  ASSERT_EQ(loaded.hierarchy.num_levels(), state.hierarchy.num_levels());
  for (int l = 0; l < state.hierarchy.num_levels(); ++l) {
    EXPECT_EQ((Eigen::MatrixXd(state.hierarchy.up[l]) - Eigen::MatrixXd(loaded.hierarchy.up[l]))
                  .cwiseAbs()
                  .maxCoeff(),
              0.0);
    EXPECT_EQ(state.hierarchy.meshes[l].F, loaded.hierarchy.meshes[l].F);
  }
  std::filesystem::remove_all(dir);
}

TEST(StageOneCheckpoint, MissingAndCorruptFilesAreInputErrors) {
  const std::filesystem::path dir = testing::fresh_folder();
  std::filesystem::create_directories(dir);
  EXPECT_THROW(load_checkpoint((dir / "none.pt").string(), tiny_config(), torch::kCPU),
               geometry::InputError);
  std::ofstream(dir / "bad.pt") << "not a checkpoint";
  try {
    load_checkpoint((dir / "bad.pt").string(), tiny_config(), torch::kCPU);
    FAIL() << "expected an InputError";
  } catch (const geometry::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.pt"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(dir);
}

TEST(StageOneTraining, NonFiniteLossStopsNamingStepAndTerm) {
  const Config config = tiny_config();
  const torch::Tensor shapes = training_shapes();
  StageOneState state = make_stage_one(config, testing::small_human().template_mesh, shapes,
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
  const Config config = tiny_config();
  const torch::Tensor shapes = training_shapes();
  StageOneState state = make_stage_one(config, testing::small_human().template_mesh, shapes,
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
