#include "learn/evaluation/evaluate.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <sstream>

#include <nlohmann/json.hpp>

#include "geometry/body/body_family.h"
#include "geometry/core/error.h"
#include "geometry/mesh/adjacency.h"
#include "gpu/make_backend.h"
#include "gpu/r_deform.h"
#include "learn/common/config.h"
#include "learn/evaluation/correlation.h"
#include "learn/evaluation/metrics.h"
#include "learn/evaluation/report.h"
#include "learn/learn_fixtures.h"
#include "learn/stages/model.h"
#include "learn/stages/train.h"

namespace arapd::learn {
namespace {
namespace fs = std::filesystem;
using geometry::Index;
using geometry::MatrixX3d;

// One tiny Stage I run per test process (configs/tiny.toml on the small human collection).
const std::string& tiny_run() {
  static const std::string dir = [] {
    const fs::path run = testing::remove_at_exit(
        fs::path(::testing::TempDir()) / ("arapd_learn_eval_run_" + std::to_string(::getpid())));
    fs::remove_all(run);
    std::ostringstream out;
    TrainOptions options;
    options.config_path = testing::source_path("configs/tiny.toml");
    options.data_dir = testing::small_human_dir();
    options.run_dir = run.string();
    options.out = &out;
    train(options);
    return run.string();
  }();
  return dir;
}

std::vector<MatrixX3d> test_shapes() {
  std::vector<MatrixX3d> shapes;
  for (std::int64_t i : testing::small_human().split.test)
    shapes.push_back(testing::small_human().shapes.shape(i).cast<double>());
  return shapes;
}

TEST(Evaluate, LatentOptimizationReducesTheErrorOfTheEncodersCodes) {
  TrainedModel model = TrainedModel::load(tiny_run());
  const std::vector<MatrixX3d> test = test_shapes();
  ASSERT_FALSE(test.empty());
  const Eigen::MatrixXd encoded = model.encode(test);
  const std::vector<MatrixX3d> before = model.decode(encoded);
  const Eigen::MatrixXd optimized = model.optimize_codes(test, 30, 0.05);
  ASSERT_EQ(optimized.rows(), encoded.rows());
  ASSERT_EQ(optimized.cols(), encoded.cols());
  EXPECT_TRUE(optimized.allFinite());
  EXPECT_LT(mean_vertex_error(model.decode(optimized), test), mean_vertex_error(before, test));
  // The decoder is frozen: the encoder's codes decode exactly as before.
  const std::vector<MatrixX3d> after = model.decode(encoded);
  for (std::size_t s = 0; s < test.size(); ++s) EXPECT_EQ(after[s], before[s]);
  // 0 iterations are the encoder's codes.
  EXPECT_EQ(model.optimize_codes(test, 0), encoded);
  EXPECT_THROW(model.optimize_codes(test, 5, -1.0), geometry::InputError);
}

// The largest vertex error is one vertex's distance; the mean spreads it over all vertices.
TEST(Evaluate, MaxVertexErrorIsTheLargestDistance) {
  MatrixX3d a = MatrixX3d::Zero(4, 3), b = MatrixX3d::Zero(4, 3), c = MatrixX3d::Zero(4, 3);
  b(2, 1) = 0.5;              // shape 0: one vertex 0.5 away
  c.row(3) << 0.3, 0.4, 0.0;  // shape 1: one vertex 0.5 away along two axes, another 0.1
  c(0, 2) = 0.1;
  EXPECT_DOUBLE_EQ(max_vertex_error({a, a}, {b, c}), 0.5);
  EXPECT_DOUBLE_EQ(mean_vertex_error({a, a}, {b, c}), (0.5 + 0.5 + 0.1) / 8);
  EXPECT_DOUBLE_EQ(max_vertex_error({a}, {a}), 0.0);
  EXPECT_THROW(max_vertex_error({a}, {MatrixX3d::Zero(3, 3)}), geometry::InputError);
  EXPECT_THROW(max_vertex_error({}, {}), geometry::InputError);
}

TEST(Evaluate, EvaluatesATinyRunWithTheExpectedCounts) {
  EvaluateOptions options;
  options.run_dir = tiny_run();
  options.samples = 10;
  options.et_samples = 4;
  options.optimize_iterations = 10;
  options.reference_shapes = 30;
  std::ostringstream progress;
  options.progress = &progress;
  const Evaluation ev = evaluate(options);
  const auto& data = testing::small_human();
  EXPECT_EQ(ev.checkpoint, "stage1");
  EXPECT_EQ(ev.units, "m");
  EXPECT_TRUE(ev.paper_units);
  EXPECT_EQ(ev.samples, 10);
  EXPECT_EQ(ev.et_samples, 4);
  EXPECT_EQ(ev.train_shapes, static_cast<std::int64_t>(data.split.train.size()));
  EXPECT_EQ(ev.test_shapes, static_cast<std::int64_t>(data.split.test.size()));
  for (const Metric* m : {&ev.e_r, &ev.e_r_opt, &ev.e_t, &ev.d_w, &ev.d_w_train, &ev.d_n}) {
    EXPECT_TRUE(m->available) << m->reason;
    EXPECT_TRUE(std::isfinite(m->value));
    EXPECT_GE(m->value, 0.0);
  }
  EXPECT_LE(ev.e_r_opt.value, ev.e_r.value * 1.01);
  EXPECT_EQ(ev.e_r.count, ev.test_shapes);
  EXPECT_EQ(ev.d_w.count, 10);
  EXPECT_EQ(ev.d_w_train.count, 10);
  EXPECT_EQ(ev.reference_shapes, 30);
  EXPECT_EQ(ev.reference_seed, 4u);  // the dataset's seed 3, plus 1
  EXPECT_EQ(ev.d_n.count, 10);
  EXPECT_EQ(ev.e_t.count, 4);
  EXPECT_EQ(ev.d_n_per_shape.size(), 10u);
  EXPECT_EQ(ev.e_t_per_shape.size(), 4u);
  EXPECT_EQ(ev.r_deform.size(), 4u);
  EXPECT_EQ(ev.fit_iterations.size(), 4u);
  // With 4 samples a correlation exists unless a vector is constant; either way it says so.
  if (ev.pearson.available) {
    EXPECT_LE(std::abs(ev.pearson.value), 1.0 + 1e-12);
    EXPECT_LE(std::abs(ev.spearman.value), 1.0 + 1e-12);
  } else {
    EXPECT_FALSE(ev.pearson.reason.empty());
  }
  EXPECT_NE(progress.str().find("d_W"), std::string::npos);
  EXPECT_EQ(report_unit(ev, "e_r"), "mm");
  EXPECT_EQ(report_unit(ev, "d_W"), "cm");

  // The table has a header and one row per evaluation; the JSON has every metric.
  const std::string table = format_table({ev, ev});
  EXPECT_NE(table.find("e_r (mm)"), std::string::npos) << table;
  EXPECT_NE(table.find("d_W (cm)"), std::string::npos) << table;
  EXPECT_NE(table.find("d_W train (cm)"), std::string::npos) << table;
  EXPECT_NE(table.find("d_W against 30 fresh shapes"), std::string::npos) << table;
  EXPECT_EQ(std::count(table.begin(), table.end(), '['), 2) << table;
  const nlohmann::json json = nlohmann::json::parse(evaluation_json({ev}, options));
  ASSERT_EQ(json["runs"].size(), 1u);
  const auto& run = json["runs"][0];
  EXPECT_EQ(run["samples"], 10);
  EXPECT_EQ(run["metrics"]["e_t"]["unit"], "mm");
  EXPECT_NEAR(run["metrics"]["d_W"]["value"].get<double>(), 100.0 * ev.d_w.value, 1e-9);
  EXPECT_NEAR(run["metrics"]["d_W_train"]["value"].get<double>(), 100.0 * ev.d_w_train.value, 1e-9);
  EXPECT_EQ(run["reference"]["shapes"], 30);
  // Provenance: the Stage I checkpoint of a finished Stage I (tiny: 3 + 3 epochs).
  const auto& from = run["checkpoint_provenance"];
  EXPECT_EQ(fs::path(from["path"].get<std::string>()).filename(), "stage1.pt") << from.dump();
  EXPECT_EQ(from["phase"], "done") << from.dump();
  EXPECT_EQ(from["round"], 0) << from.dump();
  EXPECT_GT(from["step"].get<std::int64_t>(), 0) << from.dump();
  EXPECT_EQ(from["bytes"].get<std::uintmax_t>(), fs::file_size(from["path"].get<std::string>()));
  EXPECT_EQ(from["modified_utc"].get<std::string>().size(), 20u) << from.dump();
  // The largest vertex error bounds the mean, in mm like e_r, and is printed under the table.
  ASSERT_TRUE(ev.e_r_max.available);
  EXPECT_GE(ev.e_r_max.value, ev.e_r.value);
  EXPECT_NEAR(run["metrics"]["e_r_max"]["value"].get<double>(), 1000.0 * ev.e_r_max.value, 1e-9);
  EXPECT_NE(table.find("largest vertex error of e_r's reconstructions"), std::string::npos)
      << table;
  EXPECT_EQ(run["per_shape"]["e_t_data_units"].size(), 4u);

  // Same options, same numbers (seeded sampling, deterministic fits).
  options.progress = nullptr;
  const Evaluation again = evaluate(options);
  EXPECT_EQ(again.d_w.value, ev.d_w.value);
  EXPECT_EQ(again.e_t_per_shape, ev.e_t_per_shape);

  // A dataset without a body model: e_t and corr are n/a with the reason, the rest is there.
  const fs::path imported = testing::fresh_folder("_imported");
  fs::copy(testing::small_human_dir(), imported, fs::copy_options::recursive);
  fs::remove(imported / "body_model.json");
  options.data_dir = imported.string();
  options.optimize_iterations = 0;
  const Evaluation no_model = evaluate(options);
  EXPECT_FALSE(no_model.e_t.available);
  EXPECT_NE(no_model.e_t.reason.find("no body model"), std::string::npos) << no_model.e_t.reason;
  EXPECT_FALSE(no_model.pearson.available);
  EXPECT_FALSE(no_model.e_r_opt.available);
  EXPECT_TRUE(no_model.d_w.available);
  EXPECT_NE(format_table({no_model}).find("n/a"), std::string::npos);
  fs::remove_all(imported);

  // Bad input: not a run, an unknown checkpoint, cuda without a CUDA LibTorch, R < 0.
  EvaluateOptions bad;
  bad.run_dir = tiny_run();
  bad.reference_shapes = -1;
  EXPECT_THROW(evaluate(bad), geometry::InputError);
  bad.reference_shapes = 2000;
  bad.run_dir = (fs::path(tiny_run()) / "nowhere").string();
  EXPECT_THROW(evaluate(bad), geometry::InputError);
  bad.run_dir = tiny_run();
  bad.checkpoint = "round_99";
  EXPECT_THROW(evaluate(bad), geometry::InputError);
  bad.checkpoint.clear();
  if (!torch::cuda::is_available()) {
    bad.gpu_backend = gpu::BackendKind::kCuda;
    EXPECT_THROW(evaluate(bad), geometry::InputError);
  }
}

// d_W's reference set comes from the family's generator (issue 16; paper Sec. 4): rebuilt from
// the manifest with the dataset's own seed it gives back the dataset's shapes bit for bit, so a
// fresh seed draws from the very distribution the training shapes came from. A collection
// without a generator has d_W n/a, with the reason, and d_W train.
TEST(Evaluate, DWReferenceIsDrawnFromTheDatasetsOwnGenerator) {
  const auto& data = testing::small_human();
  geometry::BodyFamilyOptions family =
      geometry::family_options(data.manifest, static_cast<Index>(data.shapes.num_points));
  EXPECT_EQ(family.seed, 3u);
  family.count = data.shapes.num_shapes;
  const geometry::ShapeCollection again = geometry::make_body_family(family);
  ASSERT_EQ(again.shapes.num_shapes, data.shapes.num_shapes);
  ASSERT_EQ(again.shapes.num_points, data.shapes.num_points);
  double largest = 0;
  for (std::int64_t k = 0; k < data.shapes.num_shapes; ++k)
    largest = std::max(
        largest, double((again.shapes.shape(k) - data.shapes.shape(k)).cwiseAbs().maxCoeff()));
  EXPECT_EQ(largest, 0.0);
  EXPECT_EQ(again.template_mesh.F, data.template_mesh.F);

  // A fresh draw is another sample of that distribution: the generated shapes of the tiny run
  // are about as far from it as from the training shapes, not 0 and not orders away.
  EvaluateOptions options;
  options.run_dir = tiny_run();
  options.samples = 10;
  options.et_samples = 0;
  options.optimize_iterations = 0;
  options.reference_shapes = 40;
  options.reference_seed = 11;
  const Evaluation ev = evaluate(options);
  ASSERT_TRUE(ev.d_w.available) << ev.d_w.reason;
  EXPECT_EQ(ev.reference_seed, 11u);
  EXPECT_GT(ev.d_w.value, 0.0);
  EXPECT_LT(ev.d_w.value, 10.0 * ev.d_w_train.value);
  EXPECT_GT(ev.d_w.value, 0.1 * ev.d_w_train.value);

  // An imported collection (no built-in family): d_W n/a with the reason, d_W train measured.
  const fs::path imported = testing::fresh_folder("_no_family");
  fs::copy(testing::small_human_dir(), imported, fs::copy_options::recursive);
  {
    std::ifstream in(imported / "manifest.json");
    nlohmann::json manifest = nlohmann::json::parse(in);
    manifest["family"] = "scans";
    std::ofstream(imported / "manifest.json") << manifest.dump(2);
  }
  options.data_dir = imported.string();
  const Evaluation none = evaluate(options);
  EXPECT_FALSE(none.d_w.available);
  EXPECT_NE(none.d_w.reason.find("not a built-in family"), std::string::npos) << none.d_w.reason;
  EXPECT_TRUE(none.d_w_train.available);
  EXPECT_EQ(none.d_w_train.value, ev.d_w_train.value);
  EXPECT_NE(format_table({none}).find("d_W n/a: no generator"), std::string::npos)
      << format_table({none});
  fs::remove_all(imported);
}

// corr's r_deform is scored as Stage III scores: with the run's scoring.p_c, fit and top_k
// (here 50, affine, 2), not the defaults (80, rigid, 1).
TEST(Evaluate, RDeformUsesTheRunsScoringOptions) {
  const fs::path run = testing::fresh_folder();
  fs::copy(tiny_run(), run, fs::copy_options::recursive);
  Config config = read_config((run / "config.toml").string());
  geometry::RDeformOptions& scoring = config.scoring.r_deform;
  scoring.p_c = 50.0;
  scoring.mode = geometry::FitMode::kAffine;
  scoring.top_k = 2;
  std::ofstream(run / "config.toml") << to_toml(config);
  EvaluateOptions options;
  options.run_dir = run.string();
  options.samples = 6;
  options.et_samples = 6;
  options.seed = 11;
  options.optimize_iterations = 0;
  const Evaluation ev = evaluate(options);
  ASSERT_EQ(ev.r_deform.size(), 6u);

  // The same scores directly: the sampled shapes against the training shapes closest to their
  // codes (brute force here), by the cpu backend.
  TrainedModel model = TrainedModel::load(run.string());
  const Eigen::MatrixXd codes = model.sample_codes(6, 11);
  const geometry::ShapeStack shapes = to_shape_stack(model.decode(codes));
  const auto& data = testing::small_human();
  const std::vector<std::int64_t>& train = model.train_indices();
  geometry::ShapeStack training(static_cast<std::int64_t>(train.size()), shapes.num_points);
  for (std::size_t j = 0; j < train.size(); ++j)
    training.shape(static_cast<std::int64_t>(j)) = data.shapes.shape(train[j]);
  const Eigen::MatrixXd reference = model.training_codes();
  std::vector<std::vector<Index>> closest, nearest;
  for (Eigen::Index s = 0; s < codes.rows(); ++s) {
    const Eigen::VectorXd d = (reference.rowwise() - codes.row(s)).rowwise().squaredNorm();
    std::vector<Index> order(static_cast<std::size_t>(d.size()));
    std::iota(order.begin(), order.end(), 0);
    std::sort(order.begin(), order.end(), [&d](Index a, Index b) { return d(a) < d(b); });
    closest.push_back({order[0], order[1]});
    nearest.push_back({order[0]});
  }
  const geometry::Adjacency adjacency =
      geometry::adjacency(model.template_mesh().F, static_cast<Index>(shapes.num_points));
  const auto backend = gpu::make_backend(gpu::BackendKind::kCpu);
  const std::vector<float> expected =
      gpu::r_deform(*backend, shapes.view(), training.view(), closest, adjacency, scoring);
  const std::vector<float> defaults =
      gpu::r_deform(*backend, shapes.view(), training.view(), nearest, adjacency, {});
  double largest_difference = 0.0;
  for (std::size_t s = 0; s < 6; ++s) {
    EXPECT_EQ(ev.r_deform[s], static_cast<double>(expected[s])) << s;
    largest_difference = std::max(largest_difference, std::abs(ev.r_deform[s] - defaults[s]));
  }
  EXPECT_GT(largest_difference, 1e-6);

  // Fig. 4(b)'s sweep: at the run's own p_c it gives back corr; at another p_c the scores, so
  // the correlation, are those of r_deform with that percentile (the same samples and fits).
  options.et_samples = 6;
  options.pc_sweep = {50.0, 90.0};
  const Evaluation swept = evaluate(options);
  ASSERT_EQ(swept.pc_sweep.size(), 2u);
  if (swept.pearson.available) {
    EXPECT_DOUBLE_EQ(swept.pc_sweep[0].pearson, swept.pearson.value);
    EXPECT_DOUBLE_EQ(swept.pc_sweep[0].spearman, swept.spearman.value);
    geometry::RDeformOptions at90 = scoring;
    at90.p_c = 90.0;
    const std::vector<float> r90 =
        gpu::r_deform(*backend, shapes.view(), training.view(), closest, adjacency, at90);
    EXPECT_NEAR(swept.pc_sweep[1].pearson,
                pearson(std::vector<double>(r90.begin(), r90.end()), swept.e_t_per_shape), 1e-12);
  }
  options.pc_sweep = {100.0};
  EXPECT_THROW(evaluate(options), geometry::InputError);
  fs::remove_all(run);
}

}  // namespace
}  // namespace arapd::learn
