// Stages II and III and the alternation (issue #5): the scoring pieces on known inputs, Stage II
// lowering l_reg on p_sync codes, Stage III's weights and bounds, `--stage all` with per-round
// checkpoints and a resume that equals an uninterrupted run, and every ablation / baseline
// setting training end to end.
#include "learn/stages/alternation.h"

#include <ATen/CPUGeneratorImpl.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "geometry/core/error.h"
#include "gpu/cpu/cpu_backend.h"
#include "learn/common/tensor_convert.h"
#include "learn/common/variant.h"
#include "learn/diffusion/denoising_loss.h"
#include "learn/diffusion/draw_codes.h"
#include "learn/learn_fixtures.h"
#include "learn/stages/checkpoint.h"
#include "learn/stages/model.h"
#include "learn/stages/scoring.h"
#include "learn/stages/stage_one.h"
#include "learn/stages/train.h"

namespace arapd::learn {
namespace {
namespace fs = std::filesystem;

TEST(Scoring, LatentNeighboursExcludeSelfAndSortByDistance) {
  const torch::Tensor reference = torch::tensor({{0.0, 0.0}, {1.0, 0.0}, {3.0, 0.0}, {0.0, 0.5}});
  const auto self = latent_neighbours(reference, reference, 2, /*exclude_self=*/true);
  ASSERT_EQ(self.size(), 4u);
  EXPECT_EQ(self[0], (std::vector<geometry::Index>{3, 1}));
  EXPECT_EQ(self[1], (std::vector<geometry::Index>{0, 3}));
  EXPECT_EQ(self[2], (std::vector<geometry::Index>{1, 0}));
  const auto other = latent_neighbours(torch::tensor({{2.9, 0.1}}), reference, 1, false);
  EXPECT_EQ(other[0], (std::vector<geometry::Index>{2}));
  EXPECT_THROW(latent_neighbours(reference, reference, 4, true), std::invalid_argument);
}

TEST(Scoring, SigmaZeroMedianAndWeights) {
  // Nearest-neighbour distances 0.5, 1, 0.5, 2: mean 1, half of it 0.5.
  const torch::Tensor codes = torch::tensor({{0.0}, {1.0}, {-0.5}, {3.0}});
  EXPECT_NEAR(sigma_zero(codes, 0.5), 0.5 * (0.5 + 1.0 + 0.5 + 2.0) / 4.0, 1e-12);
  EXPECT_DOUBLE_EQ(median({3.0f, 1.0f, 2.0f}), 2.0);
  EXPECT_DOUBLE_EQ(median({4.0f, 1.0f, 3.0f, 2.0f}), 2.5);
  EXPECT_THROW(median({}), std::invalid_argument);
  const torch::Tensor w = score_weights({0.0f, 2.0f, 4.0f}, 2.0);
  EXPECT_FLOAT_EQ(w[0].item<float>(), 1.0f);
  EXPECT_NEAR(w[1].item<float>(), std::exp(-0.5), 1e-6);  // r = eta: exp(-1/2)
  EXPECT_NEAR(w[2].item<float>(), std::exp(-2.0), 1e-6);
}

// A Stage I state trained briefly on the small human collection (tiny config).
struct TinyRun {
  Config config;
  RunState state;
  torch::Tensor shapes;
  gpu::CpuBackend backend;
  AlternationData data;

  explicit TinyRun(Config c) : config(std::move(c)) {
    torch::set_num_threads(1);
    const geometry::ShapeCollection& collection = testing::small_human();
    shapes = testing::training_shapes();
    state = make_stage_one(config, collection.template_mesh, shapes, collection.split.train,
                           torch::kCPU);
    train_autoencoder(state, shapes, nullptr);
    encode_training_set(state, shapes);
    train_diffusion(state, nullptr);
    data = make_alternation_data(state, shapes, backend);
  }
};

TEST(StageTwo, RegularizerIsFiniteNonNegativeAndReachesTheDecoder) {
  TinyRun run(testing::tiny_config());
  at::Generator g = at::make_generator<at::CPUGeneratorImpl>(4);
  const torch::Tensor codes = draw_codes(run.state, 3, 4, g);
  run.state.autoencoder->zero_grad();
  const torch::Tensor l_reg = mean_regularizer(run.state, run.data, codes, g);
  EXPECT_EQ(l_reg.dim(), 0);
  EXPECT_TRUE(std::isfinite(l_reg.item<double>()));
  EXPECT_GT(l_reg.item<double>(), 0.0);  // a trained decoder does not only move rigidly
  l_reg.backward();
  double gradient = 0.0;
  for (const auto& p : run.state.autoencoder->parameters())
    if (p.grad().defined()) gradient += p.grad().abs().sum().item<double>();
  EXPECT_GT(gradient, 0.0);
}

TEST(StageTwo, FineTuningLowersTheRegularizer) {
  Config config = testing::tiny_config();
  config.stages.autoencoder_epochs = 12;
  config.regularizer.weight = 10.0;  // the regularizer dominates, so its decrease is clear
  config.regularizer.lr = 1e-3;
  config.regularizer.samples_per_step = 4;
  TinyRun run(config);
  run.state.phase = Phase::kDecoder;
  run.state.epoch = 0;
  std::vector<double> l_reg;
  train_decoder_stage(run.state, run.data,
                      [&](Phase phase, int, const RoundMeasures& m, double, double) {
                        EXPECT_EQ(phase, Phase::kDecoder);
                        l_reg.push_back(m.l_reg);
                      });
  ASSERT_EQ(l_reg.size(), 12u);
  const double first = (l_reg[0] + l_reg[1]) / 2, last = (l_reg[10] + l_reg[11]) / 2;
  EXPECT_LT(last, 0.8 * first) << "l_reg from " << first << " to " << last;
}

TEST(StageThree, ScoresWeightsAndBoundsAreMeasured) {
  TinyRun run(testing::tiny_config());
  run.state.phase = Phase::kDecoder;
  begin_latent_stage(run.state, run.data);
  EXPECT_EQ(run.state.phase, Phase::kLatent);
  EXPECT_GT(run.state.eta, 0.0);
  EXPECT_GT(run.state.sigma_0, 0.0);
  // The training codes' own scores have eta as their median (by definition).
  const std::vector<float> own = score_codes(run.state, run.data, run.state.codes, true);
  EXPECT_NEAR(median(own), run.state.eta, 1e-9);
  std::vector<RoundMeasures> measures;
  train_latent_stage(run.state, run.data, [&](Phase, int, const RoundMeasures& m, double, double) {
    measures.push_back(m);
  });
  ASSERT_EQ(measures.size(), 1u);
  const auto N = run.state.codes.size(0);
  ASSERT_EQ(run.state.synthetic_weights.size(0), N * run.config.scoring.synthetic_factor);
  EXPECT_GT(run.state.synthetic_weights.min().item<float>(), 0.0f);
  EXPECT_LE(run.state.synthetic_weights.max().item<float>(), 1.0f);
  EXPECT_NEAR(measures[0].mean_weight, run.state.synthetic_weights.mean().item<double>(), 1e-6);
  EXPECT_GT(measures[0].synthetic_loss, 0.0);
  EXPECT_TRUE(std::isfinite(measures[0].data_loss));
}

// stages.ema (issue 16 item 4): "carry" leaves Stage I's EMA as it is at the start of Stage III;
// "restart" re-seeds it with the live denoiser and averages at a decay matched to the stage.
TEST(StageThree, EmaIsCarriedOrRestartedPerStage) {
  auto max_difference = [](EDMPrecond& a, EDMPrecond& b) {
    double worst = 0.0;
    auto pa = a->parameters(), pb = b->parameters();
    for (std::size_t i = 0; i < pa.size(); ++i)
      worst = std::max(worst, (pa[i] - pb[i]).abs().max().item<double>());
    return worst;
  };
  for (EmaPolicy policy : {EmaPolicy::kCarry, EmaPolicy::kRestart}) {
    Config config = testing::tiny_config();
    config.stages.ema = policy;
    TinyRun run(config);
    ASSERT_GT(max_difference(run.state.denoiser_ema, run.state.denoiser), 1e-6);
    run.state.phase = Phase::kDecoder;
    begin_latent_stage(run.state, run.data);
    const double after = max_difference(run.state.denoiser_ema, run.state.denoiser);
    if (policy == EmaPolicy::kRestart)
      EXPECT_EQ(after, 0.0);
    else
      EXPECT_GT(after, 1e-6);
  }
  Config c;
  c.diffusion.ema_decay = 0.999;
  c.diffusion.repeats = 4;
  c.diffusion.batch_size = 64;
  c.stages.diffusion_epochs = 20;
  EXPECT_EQ(latent_stage_ema_decay(c, 198), 0.999);  // carry
  c.stages.ema = EmaPolicy::kRestart;
  // 20 epochs x 4 repeats x ceil(198 / 64) = 320 steps: 1 - 10 / 320.
  EXPECT_DOUBLE_EQ(latent_stage_ema_decay(c, 198), 1.0 - 10.0 / 320.0);
  c.stages.diffusion_epochs = 100000;  // a long stage keeps the configured decay
  EXPECT_EQ(latent_stage_ema_decay(c, 198), 0.999);
}

TEST(StageThree, TruncatedNoiseLevelsStayBelowSigmaZero) {
  // With the network zeroed, D(n; sigma) = c_skip n for clean codes z = 0, so the EDM loss per
  // entry is lambda c_skip^2 n^2, whose expectation is sd^2 / (sigma^2 + sd^2): at least
  // 1 / (1 + 0.09) = 0.917 when every sigma <= sigma_0 = 0.3 sd, far lower when large sigmas
  // occur (EDM's log-normal has its median at 0.6 sd).
  TinyRun run(testing::tiny_config());
  {
    torch::NoGradGuard no_grad;
    for (auto& p : run.state.denoiser->parameters()) p.zero_();
  }
  const double sd = run.state.sigma_data;
  const torch::Tensor z = torch::zeros({4000, run.config.autoencoder.latent_dim});
  const double bounded = denoising_loss(run.state, z, 0.3 * sd).mean().item<double>();
  const double unbounded =
      denoising_loss(run.state, z, std::numeric_limits<double>::infinity()).mean().item<double>();
  EXPECT_GT(bounded, 0.9);
  EXPECT_LE(bounded, 1.02);
  EXPECT_LT(unbounded, 0.8);
}

TrainOptions all_options(const fs::path& run, std::ostream& out,
                         std::vector<std::string> overrides = {}) {
  TrainOptions options;
  options.config_path = testing::source_path("configs/tiny.toml");
  options.data_dir = testing::small_human_dir();
  options.run_dir = run.string();
  options.out = &out;
  options.stage = Stage::kAll;
  options.overrides = std::move(overrides);
  return options;
}

using testing::read_log;

TEST(StageAll, RoundsCheckpointsLogAndResumeEqualsUninterrupted) {
  std::ostringstream out;
  const fs::path reference = testing::fresh_folder("_reference");
  const TrainSummary summary = train(all_options(reference, out));
  EXPECT_EQ(summary.completed_rounds, 2);
  for (const char* name : {"stage1.pt", "round_01.pt", "round_02.pt", "final.pt"})
    EXPECT_TRUE(fs::is_regular_file(reference / "checkpoints" / name)) << name;
  int round_rows = 0, decoder_rows = 0, latent_rows = 0;
  for (const auto& row : read_log(reference)) {
    if (row.value("event", "") == "round") {
      ++round_rows;
      EXPECT_GT(row["l_reg"].get<double>(), 0.0) << row.dump();
      EXPECT_GT(row["mean_w"].get<double>(), 0.0) << row.dump();
      EXPECT_GT(row["sigma_0"].get<double>(), 0.0) << row.dump();
      // tiny.toml measures the convergence estimates on 6 samples, e_t on 2 of them.
      EXPECT_GT(row["d_W"].get<double>(), 0.0) << row.dump();
      EXPECT_GT(row["e_t"].get<double>(), 0.0) << row.dump();
      EXPECT_EQ(row["estimate_fits"].get<int>(), 2) << row.dump();
    }
    if (row.contains("l_reg") && !row.contains("event")) ++decoder_rows;
    if (row.contains("synthetic_loss")) ++latent_rows;
  }
  EXPECT_EQ(round_rows, 2);
  EXPECT_EQ(decoder_rows, 2);  // 1 epoch per round in tiny
  EXPECT_EQ(latent_rows, 2);

  // Killed in round 2's Stage III (epochs: 3 AE + 3 LD of Stage I, then II, III, II, III), after
  // the "stage II done" checkpoint, resumed: Stage II is not run again, and the round's line
  // still has its l_reg, read back from the log (issue 16: it logged 0).
  {
    const fs::path run = testing::fresh_folder("_killed_in_III");
    TrainOptions killed = all_options(run, out);
    killed.stop_after_epochs = 10;
    EXPECT_THROW(train(killed), TrainingStopped);
    TrainOptions resumed;
    resumed.run_dir = run.string();
    resumed.resume = true;
    resumed.out = &out;
    train(resumed);
    int rounds = 0;
    for (const auto& row : read_log(run)) {
      if (row.value("event", "") != "round") continue;
      ++rounds;
      EXPECT_GT(row["l_reg"].get<double>(), 0.0) << row.dump();
      EXPECT_GT(row["reconstruction"].get<double>(), 0.0) << row.dump();
      EXPECT_GT(row["mean_w"].get<double>(), 0.0) << row.dump();
    }
    EXPECT_EQ(rounds, 2);
    fs::remove_all(run);
  }

  // Killed inside round 2, resumed: the same weights as the uninterrupted run.
  const fs::path run = testing::fresh_folder("_killed");
  TrainOptions killed = all_options(run, out);
  killed.stop_after_epochs = 8;
  EXPECT_THROW(train(killed), TrainingStopped);
  EXPECT_FALSE(fs::exists(run / "checkpoints" / "final.pt"));
  TrainOptions resumed;
  resumed.run_dir = run.string();
  resumed.resume = true;
  resumed.out = &out;  // the stage (all) comes from run.json
  train(resumed);
  const Config config = testing::tiny_config();
  RunState a =
      load_checkpoint((reference / "checkpoints" / "final.pt").string(), config, torch::kCPU);
  RunState b = load_checkpoint((run / "checkpoints" / "final.pt").string(), config, torch::kCPU);
  EXPECT_TRUE(testing::same_tensors(a.autoencoder->parameters(), b.autoencoder->parameters()));
  EXPECT_TRUE(testing::same_tensors(a.denoiser_ema->parameters(), b.denoiser_ema->parameters()));
  EXPECT_TRUE(torch::equal(a.codes, b.codes));
  EXPECT_EQ(a.round, 2);
  EXPECT_EQ(b.round, 2);
  EXPECT_EQ(a.phase, Phase::kFinished);

  // The final model is what TrainedModel loads by default; a round by name.
  TrainedModel model = TrainedModel::load(reference.string());
  EXPECT_TRUE(model.sample_codes(4, 1).allFinite());
  EXPECT_NO_THROW(TrainedModel::load(reference.string(), gpu::BackendKind::kCpu, "round_01"));
  EXPECT_THROW(TrainedModel::load(reference.string(), gpu::BackendKind::kCpu, "round_09"),
               geometry::InputError);
  fs::remove_all(reference);
  fs::remove_all(run);
}

TEST(StageAll, FinishedStageOneRunGoesOnWithStageAll) {
  std::ostringstream out;
  const fs::path run = testing::fresh_folder();
  TrainOptions first = all_options(run, out);
  first.stage = Stage::kI;
  train(first);
  EXPECT_FALSE(fs::exists(run / "checkpoints" / "final.pt"));
  TrainOptions more;
  more.run_dir = run.string();
  more.resume = true;
  more.stage = Stage::kAll;
  more.out = &out;
  EXPECT_EQ(train(more).completed_rounds, 2);
  EXPECT_TRUE(fs::is_regular_file(run / "checkpoints" / "final.pt"));
  fs::remove_all(run);
}

// Every ablation and the baseline are settings; each trains and samples (paper Table 1 rows).
// Every Table 1 variant through `arapd-train --variant` (issue 16 item 3): each trains, samples,
// records the variant's config, and runs the autoencoder and the latent model for as many
// epochs as ARAPDiffusion (tiny.toml: 3 + 2 rounds x 1 of each); ARAPReg's Stage I carries its
// own l_reg at every epoch, NoDeReg's Stage II epochs carry none.
TEST(StageAll, AblationsAndBaselineTrainAndSampleWithEqualBudgets) {
  const Config tiny = read_config(testing::source_path("configs/tiny.toml"));
  for (const char* name :
       {"ARAPDiffusion", "NoReg", "NoDeReg", "NoLaReg", "AlterDiff", "ARAPReg"}) {
    SCOPED_TRACE(name);
    std::ostringstream out;
    const fs::path run = testing::fresh_folder(std::string("_") + name);
    TrainOptions options = all_options(run, out);
    options.variant = name;
    const TrainSummary summary = train(options);
    const bool no_rounds = std::string(name) == "NoReg" || std::string(name) == "ARAPReg";
    EXPECT_EQ(summary.completed_rounds, no_rounds ? 0 : 2);
    EXPECT_TRUE(fs::is_regular_file(run / "checkpoints" / "final.pt"));
    const Config recorded = read_config((run / "config.toml").string());
    EXPECT_EQ(recorded, apply_variant(tiny, parse_variant(name)));
    TrainedModel model = TrainedModel::load(run.string());
    const Eigen::MatrixXd codes = model.sample_codes(200, 3);
    EXPECT_TRUE(codes.allFinite());
    if (std::string(name) == "ARAPReg") {
      // Prior sampling: standard normal codes.
      EXPECT_NEAR(codes.mean(), 0.0, 0.1);
      EXPECT_NEAR(std::sqrt(codes.array().square().mean()), 1.0, 0.1);
    }
    int autoencoder_rows = 0, latent_rows = 0, regularized_rows = 0;
    for (const auto& row : read_log(run)) {
      if (row.contains("event") || !row.contains("epoch")) continue;
      const std::string stage = row.value("stage", ""), phase = row.value("phase", "");
      const bool autoencoder = phase == "autoencoder" || stage == "II";
      autoencoder_rows += autoencoder;
      latent_rows += phase == "diffusion" || stage == "III";
      if (row.contains("l_reg")) {
        ++regularized_rows;
        EXPECT_GT(row["l_reg"].get<double>(), 0.0) << row.dump();
      }
      if (std::string(name) == "NoLaReg" && row.contains("synthetic_loss")) {
        EXPECT_EQ(row["synthetic_loss"].get<double>(), 0.0);
      }
    }
    EXPECT_EQ(autoencoder_rows, 5);
    EXPECT_EQ(latent_rows, std::string(name) == "ARAPReg" ? 0 : 5);
    const int expected_regularized = std::string(name) == "ARAPReg" ? 5  // every Stage I epoch
                                     : no_rounds || std::string(name) == "NoDeReg" ? 0
                                                                                   : 2;
    EXPECT_EQ(regularized_rows, expected_regularized);
    fs::remove_all(run);
  }
  std::ostringstream out;
  TrainOptions resume = all_options(testing::fresh_folder("_variant_resume"), out);
  resume.variant = "Bogus";
  EXPECT_THROW(train(resume), geometry::InputError);
}

}  // namespace
}  // namespace arapd::learn
