// Conditional generation (paper section "Conditional Generation", issue 20): the condition
// encoder, the conditional denoiser on a tiny problem, `--stage conditional` end to end with
// resume, the completion model and its checks of a scan.
#include <gtest/gtest.h>

#include <ATen/CPUGeneratorImpl.h>

#include <filesystem>
#include <sstream>

#include "geometry/collection/point_collection.h"
#include "geometry/core/error.h"
#include "geometry/core/file_util.h"
#include "geometry/io/npy.h"
#include "learn/conditional/condition_encoder.h"
#include "learn/conditional/conditional_model.h"
#include "learn/conditional/conditional_state.h"
#include "learn/conditional/train_conditional.h"
#include "learn/conditional/views.h"
#include "learn/diffusion/denoising_loss.h"
#include "learn/evaluation/completion_eval.h"
#include "learn/learn_fixtures.h"
#include "learn/stages/train.h"

namespace arapd::learn {
namespace {
namespace fs = std::filesystem;

ConditionalConfig small_encoder() {
  ConditionalConfig c;
  c.view_points = 64;
  c.tokens = 6;
  c.radius = 0.4;
  c.neighbours = 8;
  c.width = 16;
  return c;
}

TEST(ConditionEncoder, TokensAreInvariantToThePointOrder) {
  torch::manual_seed(3);
  ConditionEncoder encoder(small_encoder());
  const torch::Tensor points = torch::randn({2, 64, 3});
  const torch::Tensor tokens = encoder->forward(points);
  ASSERT_EQ(tokens.sizes(), (std::vector<std::int64_t>{2, 7, 16}));
  const torch::Tensor shuffled = points.index_select(1, torch::randperm(64, torch::kLong));
  EXPECT_TRUE(torch::allclose(encoder->forward(shuffled), tokens, 1e-5, 1e-6));
  // A different view gives different tokens.
  EXPECT_FALSE(torch::allclose(encoder->forward(points + 0.3), tokens, 1e-3, 1e-3));
}

TEST(PartialView, KeepsTheSideFacingTheViewpointAndDependsOnTheSeedOnly) {
  const geometry::ShapeCollection& data = testing::small_human();
  ConditionalConfig c;
  c.view_points = 200;
  c.view_noise = 0.0;
  const geometry::MatrixX3d V = data.shapes.shape(0).cast<double>();
  const PartialView a = make_partial_view(V, data.template_mesh.F, 0, 1, c, 5, ViewStream::kTest);
  const PartialView b = make_partial_view(V, data.template_mesh.F, 0, 1, c, 5, ViewStream::kTest);
  const PartialView other =
      make_partial_view(V, data.template_mesh.F, 0, 1, c, 5, ViewStream::kTraining);
  EXPECT_EQ(a.points.rows(), 200);
  EXPECT_TRUE(a.points == b.points);
  EXPECT_FALSE(a.points == other.points);
  EXPECT_NEAR(a.direction.norm(), 1.0, 1e-12);
  // Front-facing samples lie on the viewpoint's side of the shape on average.
  const Eigen::Vector3d centre = V.colwise().mean().transpose();
  const double side = ((a.points.rowwise() - centre.transpose()) * a.direction).mean();
  EXPECT_GT(side, 0.0);
}

// The conditional denoiser: four codes, each shape's views a cloud around its own centre; after
// training, a view of shape i draws codes next to code i, and the condition changes the output.
TEST(ConditionalNet, AViewOfATrainingShapeRecoversItsCode) {
  Config config = testing::tiny_config();
  config.autoencoder.latent_dim = 4;
  config.diffusion.tokens = 2;
  config.diffusion.width = 32;
  config.diffusion.ff_width = 64;
  config.diffusion.steps = 12;
  config.conditional = small_encoder();
  const torch::Tensor codes = torch::tensor(
      {{1.f, 1.f, 0.f, 0.f}, {-1.f, 1.f, 0.f, 0.f}, {0.f, 0.f, 1.f, -1.f}, {0.f, 0.f, -1.f, -1.f}});
  torch::manual_seed(1);
  const torch::Tensor centres =
      torch::tensor({{1.f, 0.f, 0.f}, {-1.f, 0.f, 0.f}, {0.f, 1.f, 0.f}, {0.f, -1.f, 0.f}});
  auto views = [&](const torch::Tensor& which) {
    return centres.index_select(0, which).unsqueeze(1) + 0.2 * torch::randn({which.size(0), 64, 3});
  };
  ConditionalState s = make_conditional_state(config, torch::zeros({4}), 0.7, torch::zeros({3}),
                                              torch::ones({3}), torch::kCPU);
  for (auto& group : s.optimizer->param_groups())
    static_cast<torch::optim::AdamOptions&>(group.options()).lr(2e-3);
  const EdmSchedule schedule = s.schedule();
  const torch::Tensor x = torch::randn({4, 4});
  const torch::Tensor sigma = torch::full({4}, 0.5);
  for (int step = 0; step < 600; ++step) {
    const torch::Tensor which = torch::randint(4, {32}, s.generator, torch::kLong);
    s.optimizer->zero_grad();
    const torch::Tensor loss =
        bounded_edm_loss(s.net->denoiser, codes.index_select(0, which), schedule, s.generator,
                         std::numeric_limits<double>::infinity(), s.net->encode(views(which)))
            .sum(1)
            .mean();
    loss.backward();
    s.optimizer->step();
  }
  torch::NoGradGuard no_grad;
  s.net->eval();
  const torch::Tensor d0 =
      s.net->denoiser->forward(x, sigma, s.net->encode(views(torch::zeros({4}, torch::kLong))));
  const torch::Tensor d1 =
      s.net->denoiser->forward(x, sigma, s.net->encode(views(torch::ones({4}, torch::kLong))));
  EXPECT_GT((d0 - d1).abs().max().item<double>(), 0.1) << "the condition changes the output";
  at::Generator g = at::make_generator<at::CPUGeneratorImpl>(7);
  for (std::int64_t i = 0; i < 4; ++i) {
    const torch::Tensor drawn =
        sample_conditional(s, s.net, views(torch::full({8}, i, torch::kLong)), g);
    const torch::Tensor distances = torch::cdist(drawn, codes);  // (8, 4)
    const torch::Tensor nearest = std::get<1>(distances.min(1));
    EXPECT_GE((nearest == i).sum().item<std::int64_t>(), 7) << "shape " << i;
    EXPECT_LT(distances.select(1, i).mean().item<double>(), 0.4) << "shape " << i;
  }
}

// A tiny Stage I run, made once per test program.
const std::string& tiny_run() {
  static const std::string dir = [] {
    const fs::path run = testing::remove_at_exit(
        fs::path(::testing::TempDir()) / ("arapd_conditional_base_" + std::to_string(::getpid())));
    fs::remove_all(run);
    TrainOptions o;
    o.config_path = testing::source_path("configs/tiny.toml");
    o.data_dir = testing::small_human_dir();
    o.run_dir = run.string();
    std::ostringstream out;
    o.out = &out;
    train(o);
    return run.string();
  }();
  return dir;
}

// A copy of the tiny run (its own conditional folder).
fs::path copy_of_tiny_run(const std::string& suffix) {
  const fs::path run = testing::fresh_folder(suffix);
  fs::copy(tiny_run(), run, fs::copy_options::recursive);
  fs::remove_all(run / "conditional");
  return run;
}

ConditionalTrainOptions conditional_options(const fs::path& run, std::ostream& out) {
  ConditionalTrainOptions o;
  o.run_dir = run.string();
  o.out = &out;
  return o;
}

TEST(TrainConditional, TrainsRoundsWithScoredSyntheticCodesAndResumesExactly) {
  std::ostringstream out;
  const fs::path run = copy_of_tiny_run("_a");
  const ConditionalTrainSummary summary = train_conditional(conditional_options(run, out));
  EXPECT_EQ(summary.data_epochs, 3);
  EXPECT_EQ(summary.rounds, 1);
  EXPECT_GT(summary.mean_weight, 0.0);
  EXPECT_LE(summary.mean_weight, 1.0);
  ASSERT_TRUE(fs::is_regular_file(run / "conditional" / "final.pt"));
  const geometry::NpyArray directions =
      geometry::read_npy((run / "conditional" / "view_directions.npy").string());
  const std::int64_t train_shapes = testing::small_human().split.train.size();
  EXPECT_EQ(directions.shape, (std::vector<std::int64_t>{train_shapes * 2, 3}));
  bool drawn = false, round_line = false;
  for (const nlohmann::json& line : testing::read_log(run / "conditional")) {
    if (line.value("event", "") == "p_sync^c") {
      drawn = true;
      EXPECT_EQ(line["codes"], train_shapes);
      EXPECT_GT(line["mean_r_deform"].get<double>(), 0.0);
      EXPECT_GT(line["eta"].get<double>(), 0.0);
    }
    if (line.value("phase", "") == "round") {
      round_line = true;
      EXPECT_GT(line["synthetic_loss"].get<double>(), 0.0);
    }
  }
  EXPECT_TRUE(drawn);
  EXPECT_TRUE(round_line);

  // Killed in the data phase and after the draw of p_sync^c: resumed, the same model.
  for (int stop_after : {2, 4}) {
    const fs::path killed = copy_of_tiny_run("_k" + std::to_string(stop_after));
    ConditionalTrainOptions o = conditional_options(killed, out);
    o.stop_after_epochs = stop_after;
    EXPECT_THROW(train_conditional(o), TrainingStopped);
    EXPECT_FALSE(fs::exists(killed / "conditional" / "final.pt"));
    o.stop_after_epochs = -1;
    o.resume = true;
    train_conditional(o);
    const Config config = read_config((run / "conditional" / "config.toml").string());
    ConditionalState x =
        load_conditional((run / "conditional" / "final.pt").string(), config, torch::kCPU);
    ConditionalState y =
        load_conditional((killed / "conditional" / "final.pt").string(), config, torch::kCPU);
    EXPECT_TRUE(testing::same_tensors(x.net->parameters(), y.net->parameters())) << stop_after;
    EXPECT_TRUE(testing::same_tensors(x.ema->parameters(), y.ema->parameters())) << stop_after;
    EXPECT_EQ(x.step, y.step);
  }
}

TEST(TrainConditional, RefusesWhatItCannotTrainAndCreatesNothing) {
  std::ostringstream out;
  const fs::path run = copy_of_tiny_run("_bad");
  ConditionalTrainOptions o = conditional_options(run, out);
  o.overrides = {"diffusion.width=8"};
  try {
    train_conditional(o);
    ADD_FAILURE() << "no error";
  } catch (const geometry::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("only conditional.* fields"), std::string::npos);
  }
  EXPECT_FALSE(fs::exists(run / "conditional"));
  o.overrides = {};
  o.resume = true;
  EXPECT_THROW(train_conditional(o), geometry::InputError);
  EXPECT_FALSE(fs::exists(run / "conditional"));
  // A run folder without a finished Stage I.
  const fs::path empty = testing::fresh_folder("_empty");
  fs::create_directories(empty);
  EXPECT_THROW(train_conditional(conditional_options(empty, out)), geometry::InputError);
  // No conditional model yet: the message names the command that trains one.
  try {
    ConditionalModel::check_run(run.string());
    ADD_FAILURE() << "no error";
  } catch (const geometry::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("arapd-train --stage conditional --run"),
              std::string::npos)
        << e.what();
  }
}

TEST(ConditionalModel, CompletesScansChecksThemAndNoticesAChangedDecoder) {
  std::ostringstream out;
  const fs::path run = copy_of_tiny_run("_model");
  train_conditional(conditional_options(run, out));
  ConditionalModel model = ConditionalModel::load(run.string());
  const geometry::ShapeCollection& data = testing::small_human();
  const std::int64_t s = data.split.test.front();
  const geometry::MatrixX3d truth = data.shapes.shape(s).cast<double>();
  const PartialView view = model.test_view(truth, s, 0);
  EXPECT_TRUE(model.check_scan(view.points, "scan").empty());
  const Eigen::MatrixXd a = model.complete_codes(view.points, 3, 11);
  EXPECT_EQ(a.rows(), 3);
  EXPECT_EQ(a.cols(), model.base().latent_dim());
  EXPECT_TRUE(a.isApprox(model.complete_codes(view.points, 3, 11)));  // seeded
  EXPECT_FALSE(a.isApprox(model.complete_codes(view.points, 3, 12)));

  CompletionEvalOptions o;
  o.n = 3;
  o.shapes = 2;
  const CompletionEval ev = evaluate_completions(model, run.string(), data, o);
  ASSERT_EQ(ev.scans.size(), 2u);
  EXPECT_LE(ev.best_of_n, ev.mean_of_n);
  EXPECT_GT(ev.best_of_n, 0.0);
  EXPECT_GT(ev.diversity, 0.0);
  EXPECT_GT(ev.scan_distance, 0.0);
  // The references: unconditional samples of the run, and the decoder's floor.
  EXPECT_LE(ev.unconditional_best_of_n, ev.unconditional_mean_of_n);
  EXPECT_GT(ev.unconditional_best_of_n, 0.0);
  EXPECT_GT(ev.reconstruction, 0.0);
  EXPECT_EQ(ev.scans[0].unconditional_error.size(), 3u);
  for (const ScanCompletion& c : ev.scans) {
    ASSERT_EQ(c.vertex_error.size(), 3u);
    const double best = *std::min_element(c.vertex_error.begin(), c.vertex_error.end());
    EXPECT_LE(best, c.vertex_error[0]);
  }
  // keep_shapes: the per-point distances behind the mean, and the completions decoded.
  const ScanCompletion kept = complete_scan(model, view.points, &truth, 2, 3, 0, true);
  ASSERT_EQ(kept.completions.size(), 2u);
  ASSERT_EQ(kept.scan_point_distance.rows(), view.points.rows());
  EXPECT_NEAR(kept.scan_point_distance.col(1).mean(), kept.scan_distance[1], 1e-12);
  EXPECT_NEAR((kept.completions[0] - truth).rowwise().norm().mean(), kept.vertex_error[0], 1e-12);

  // Bad scans: too few points, a NaN, millimetres instead of metres.
  EXPECT_THROW(model.check_scan(view.points.topRows(5), "scan"), geometry::InputError);
  geometry::MatrixX3d nan = view.points;
  nan(3, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(model.check_scan(nan, "scan"), geometry::InputError);
  try {
    model.check_scan(1000.0 * view.points, "scan.ply");
    ADD_FAILURE() << "no error";
  } catch (const geometry::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("collection's units and frame"), std::string::npos);
  }

  // The run's decoder changed after the conditional model was trained: refused on load.
  const fs::path stage1 = run / "checkpoints" / "stage1.pt";
  const fs::path other = copy_of_tiny_run("_other");
  TrainOptions retrain;
  retrain.config_path = testing::source_path("configs/tiny.toml");
  retrain.data_dir = testing::small_human_dir();
  retrain.run_dir = (other / "retrained").string();
  retrain.overrides = {"run.seed=9"};
  retrain.out = &out;
  train(retrain);
  fs::copy_file(other / "retrained" / "checkpoints" / "stage1.pt", stage1,
                fs::copy_options::overwrite_existing);
  try {
    ConditionalModel::load(run.string());
    ADD_FAILURE() << "no error";
  } catch (const geometry::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("has changed since"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace arapd::learn
