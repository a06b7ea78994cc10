#include "learn/stages/train.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "geometry/core/error.h"
#include "learn/learn_fixtures.h"
#include "learn/stages/checkpoint.h"
#include "learn/stages/model.h"

namespace arapd::learn {
namespace {
namespace fs = std::filesystem;

TrainOptions tiny_options(const fs::path& run, std::ostream& out) {
  TrainOptions options;
  options.config_path = testing::source_path("configs/tiny.toml");
  options.data_dir = testing::small_human_dir();
  options.run_dir = run.string();
  options.out = &out;
  return options;
}

void expect_same_checkpoints(const fs::path& a, const fs::path& b) {
  const Config config = read_config(testing::source_path("configs/tiny.toml"));
  RunState x = load_checkpoint(a.string(), config, torch::kCPU);
  RunState y = load_checkpoint(b.string(), config, torch::kCPU);
  const auto& same = testing::same_tensors;
  EXPECT_TRUE(same(x.autoencoder->parameters(), y.autoencoder->parameters()));
  EXPECT_TRUE(same(x.denoiser->parameters(), y.denoiser->parameters()));
  EXPECT_TRUE(same(x.denoiser_ema->parameters(), y.denoiser_ema->parameters()));
  EXPECT_TRUE(torch::equal(x.codes, y.codes));
  EXPECT_EQ(x.step, y.step);
  EXPECT_TRUE(torch::equal(x.generator.get_state(), y.generator.get_state()));
}

using testing::read_log;

// Resume equals uninterrupted: a run killed in the autoencoder phase and one killed in the
// diffusion phase both end with the weights, codes and RNG state of an uninterrupted run.
TEST(Train, ResumeAfterAKillEqualsAnUninterruptedRun) {
  std::ostringstream out;
  const fs::path reference = testing::fresh_folder("_reference");
  const TrainSummary summary = train(tiny_options(reference, out));
  EXPECT_EQ(summary.autoencoder_epochs, 3);
  EXPECT_EQ(summary.diffusion_epochs, 3);
  ASSERT_TRUE(fs::is_regular_file(reference / "checkpoints" / "stage1.pt"));
  EXPECT_TRUE(fs::is_regular_file(reference / "config.toml"));
  // Before the first periodic checkpoint (0 epochs: killed at once), inside the autoencoder
  // phase, inside the diffusion phase.
  for (int stop_after : {0, 2, 4}) {
    const fs::path run = testing::fresh_folder("_" + std::to_string(stop_after));
    TrainOptions killed = tiny_options(run, out);
    killed.stop_after_epochs = stop_after;
    EXPECT_THROW(train(killed), TrainingStopped);
    EXPECT_FALSE(fs::exists(run / "checkpoints" / "stage1.pt"));
    TrainOptions resumed = tiny_options(run, out);
    resumed.resume = true;
    resumed.config_path.clear();
    resumed.data_dir.clear();  // the run remembers its data
    train(resumed);
    expect_same_checkpoints(reference / "checkpoints" / "stage1.pt",
                            run / "checkpoints" / "stage1.pt");
    fs::remove_all(run);
  }
  // The log has one row per epoch of each phase with finite losses and rates.
  int autoencoder_rows = 0, diffusion_rows = 0;
  for (const auto& row : read_log(reference)) {
    if (!row.contains("loss")) continue;
    EXPECT_TRUE(row["loss"].is_number()) << row.dump();
    (row["phase"] == "autoencoder" ? autoencoder_rows : diffusion_rows)++;
  }
  EXPECT_EQ(autoencoder_rows, 3);
  EXPECT_EQ(diffusion_rows, 3);

  // The trained run loads for sampling: codes of the right shape, reproducible by seed,
  // decoded on the template's connectivity.
  TrainedModel model = TrainedModel::load(reference.string());
  const Eigen::MatrixXd codes = model.sample_codes(5, 42);
  EXPECT_EQ(codes.rows(), 5);
  EXPECT_EQ(codes.cols(), model.latent_dim());
  EXPECT_TRUE(codes.allFinite());
  EXPECT_EQ((codes - model.sample_codes(5, 42)).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_GT((codes - model.sample_codes(5, 43)).cwiseAbs().maxCoeff(), 0.0);
  const auto shapes = model.decode(codes);
  ASSERT_EQ(shapes.size(), 5u);
  EXPECT_EQ(shapes[0].rows(), model.num_vertices());
  const Eigen::MatrixXd again = model.encode(shapes);
  EXPECT_EQ(again.rows(), 5);
  EXPECT_EQ(model.training_codes().rows(),
            static_cast<Eigen::Index>(testing::small_human().split.train.size()));
  fs::remove_all(reference);
}

TEST(Train, RefusesBadRunsBeforeCreatingAnything) {
  std::ostringstream out;
  const fs::path run = testing::fresh_folder();
  // A non-empty folder that is not resumed.
  fs::create_directories(run);
  std::ofstream(run / "something") << "x";
  EXPECT_THROW(train(tiny_options(run, out)), geometry::InputError);
  fs::remove_all(run);
  // A bad override and --set with --resume.
  TrainOptions bad_set = tiny_options(run, out);
  bad_set.overrides = {"stages.rounds=-2"};
  EXPECT_THROW(train(bad_set), geometry::InputError);
  EXPECT_FALSE(fs::exists(run));
  // A missing data folder and an unknown backend.
  TrainOptions no_data = tiny_options(run, out);
  no_data.data_dir = (run / "nowhere").string();
  EXPECT_THROW(train(no_data), geometry::InputError);
  EXPECT_FALSE(fs::exists(run));
  // (An unknown backend name never gets here: the programs reject it; tests/apps.) cuda
  // against a CPU-only LibTorch has no device for the networks.
  if (!torch::cuda::is_available()) {
    TrainOptions no_cuda = tiny_options(run, out);
    no_cuda.gpu_backend = gpu::BackendKind::kCuda;
    EXPECT_THROW(train(no_cuda), geometry::InputError);
    EXPECT_FALSE(fs::exists(run));
  }
  // Resume of something that is not a run.
  TrainOptions resume = tiny_options(run, out);
  resume.resume = true;
  EXPECT_THROW(train(resume), geometry::InputError);
}

TEST(Train, ResumeRefusesADifferentConfig) {
  std::ostringstream out;
  const fs::path run = testing::fresh_folder();
  TrainOptions killed = tiny_options(run, out);
  killed.stop_after_epochs = 1;
  EXPECT_THROW(train(killed), TrainingStopped);
  const fs::path other = testing::fresh_folder("_config");
  fs::create_directories(other);
  std::ofstream(other / "other.toml") << "[autoencoder]\nlatent_dim = 16\n";
  TrainOptions resumed = tiny_options(run, out);
  resumed.resume = true;
  resumed.config_path = (other / "other.toml").string();
  try {
    train(resumed);
    FAIL() << "expected an InputError";
  } catch (const geometry::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("differs"), std::string::npos) << e.what();
  }
  fs::remove_all(run);
  fs::remove_all(other);
}

}  // namespace
}  // namespace arapd::learn
