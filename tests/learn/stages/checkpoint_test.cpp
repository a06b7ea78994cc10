// Tests of learn/stages/checkpoint.h: a run state comes back exactly, and training goes on from
// it as from the original; unreadable files are input errors naming the file.
#include "learn/stages/checkpoint.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "geometry/core/error.h"
#include "learn/learn_fixtures.h"
#include "learn/stages/stage_one.h"

namespace arapd::learn {
namespace {

void expect_same_tensors(const std::vector<torch::Tensor>& a, const std::vector<torch::Tensor>& b,
                         const char* what) {
  ASSERT_EQ(a.size(), b.size()) << what;
  for (std::size_t i = 0; i < a.size(); ++i)
    EXPECT_TRUE(torch::equal(a[i], b[i])) << what << " tensor " << i;
}

void expect_same_state(RunState& a, RunState& b) {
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

TEST(Checkpoint, RoundTripIsExactAndTrainingContinuesIdentically) {
  torch::set_num_threads(2);
  const Config config = testing::tiny_config();
  const torch::Tensor shapes = testing::training_shapes();
  RunState state = make_stage_one(config, testing::small_human().template_mesh, shapes,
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
  RunState loaded = load_checkpoint(path, state.config, torch::kCPU);
  expect_same_state(state, loaded);
  // Adam moments came back too: one more diffusion epoch from each gives identical weights.
  for (RunState* s : {&state, &loaded}) {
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

TEST(Checkpoint, MissingAndCorruptFilesAreInputErrors) {
  const std::filesystem::path dir = testing::fresh_folder();
  std::filesystem::create_directories(dir);
  EXPECT_THROW(load_checkpoint((dir / "none.pt").string(), testing::tiny_config(), torch::kCPU),
               geometry::InputError);
  std::ofstream(dir / "bad.pt") << "not a checkpoint";
  try {
    load_checkpoint((dir / "bad.pt").string(), testing::tiny_config(), torch::kCPU);
    FAIL() << "expected an InputError";
  } catch (const geometry::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.pt"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace arapd::learn
