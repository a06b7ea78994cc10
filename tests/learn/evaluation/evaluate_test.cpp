#include "learn/evaluation/evaluate.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <numeric>
#include <random>
#include <sstream>

#include <nlohmann/json.hpp>

#include "geometry/body/body_family.h"
#include "geometry/core/error.h"
#include "gpu/make_backend.h"
#include "learn/learn_fixtures.h"
#include "learn/stages/model.h"
#include "learn/stages/train.h"

namespace arapd::learn {
namespace {
namespace fs = std::filesystem;
using geometry::Index;
using geometry::MatrixX3d;

// S random shapes of n points; shape s lies in a unit cube centred spacing * s along x, so with a
// large spacing every shape is far from all others but itself.
std::vector<MatrixX3d> random_shapes(int S, int n, double spacing, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  std::vector<MatrixX3d> shapes;
  for (int s = 0; s < S; ++s) {
    MatrixX3d V(n, 3);
    for (int i = 0; i < n; ++i) V.row(i) << spacing * s + u(rng), u(rng), u(rng);
    shapes.push_back(V);
  }
  return shapes;
}

std::unique_ptr<gpu::Backend> cpu_backend() {
  return gpu::make_backend(gpu::BackendKind::kCpu);
}

double reference_chamfer(const MatrixX3d& a, const MatrixX3d& b) {
  return geometry::chamfer_hausdorff_reference(a, b).chamfer;
}

TEST(Evaluate, WassersteinOfASetWithItselfIsZeroAndOfATranslatedCopyTheTranslationsChamfer) {
  auto backend = cpu_backend();
  const auto shapes = random_shapes(5, 40, 10.0, 1);
  const geometry::ShapeStack A = to_shape_stack(shapes);
  const WassersteinResult self = wasserstein_distance(*backend, A.view(), A.view());
  EXPECT_NEAR(self.distance, 0.0, 1e-12);
  ASSERT_EQ(self.cost.rows(), 5);
  ASSERT_EQ(self.cost.cols(), 5);

  // Shapes are 10 apart and the translation is 0.05: the identity plan is optimal, so d_W is
  // the mean of the per-shape Chamfer distances to the translated copy.
  std::vector<MatrixX3d> moved = shapes;
  for (auto& V : moved) V.rowwise() += Eigen::RowVector3d(0.03, -0.04, 0.0);
  const geometry::ShapeStack B = to_shape_stack(moved);
  double expected = 0;
  for (std::size_t s = 0; s < shapes.size(); ++s)
    expected += reference_chamfer(shapes[s], moved[s]) / shapes.size();
  const WassersteinResult w = wasserstein_distance(*backend, A.view(), B.view());
  EXPECT_NEAR(w.distance, expected, 1e-6 * expected);
  EXPECT_GT(w.distance, 0.0);
  for (Index s = 0; s < 5; ++s) EXPECT_EQ(w.closest[s], s);

  // Sizes may differ: every shape twice on one side is still the same distribution.
  std::vector<MatrixX3d> twice = shapes;
  twice.insert(twice.end(), shapes.begin(), shapes.end());
  const geometry::ShapeStack C = to_shape_stack(twice);
  EXPECT_NEAR(wasserstein_distance(*backend, A.view(), C.view()).distance, 0.0, 1e-12);
  EXPECT_NEAR(wasserstein_distance(*backend, C.view(), A.view()).distance, 0.0, 1e-12);
  EXPECT_THROW(wasserstein_distance(*backend, A.view(), geometry::ShapeStack().view()),
               geometry::InputError);
}

TEST(Evaluate, WassersteinEqualsTheBestPermutationOnAFourByFourProblem) {
  auto backend = cpu_backend();
  // Overlapping shapes (spacing 0.3), so the optimal matching is not obvious.
  const auto a = random_shapes(4, 25, 0.3, 2);
  const auto b = random_shapes(4, 31, 0.3, 3);
  const geometry::ShapeStack A = to_shape_stack(a);
  // Different point counts per side: the backend's all-pairs kernel needs a stack per side only.
  const geometry::ShapeStack B = to_shape_stack(b);
  const WassersteinResult w = wasserstein_distance(*backend, A.view(), B.view());
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) {
      const double c =
          reference_chamfer(a[i].cast<float>().cast<double>(), b[j].cast<float>().cast<double>());
      EXPECT_NEAR(w.cost(i, j), c, 1e-5 * c);
    }
  std::vector<int> p = {0, 1, 2, 3};
  double best = std::numeric_limits<double>::infinity();
  do {
    double cost = 0;
    for (int i = 0; i < 4; ++i) cost += w.cost(i, p[i]) / 4.0;
    best = std::min(best, cost);
  } while (std::next_permutation(p.begin(), p.end()));
  EXPECT_NEAR(w.distance, best, 1e-12);
  EXPECT_NEAR(wasserstein_distance(w.cost), best, 1e-12);
}

TEST(Evaluate, NearestShapeHausdorffIsZeroForTheTrainingShapesThemselves) {
  auto backend = cpu_backend();
  const auto shapes = random_shapes(6, 30, 0.2, 4);
  const geometry::ShapeStack T = to_shape_stack(shapes);
  const std::vector<Index> closest = wasserstein_distance(*backend, T.view(), T.view()).closest;
  std::vector<Index> identity(6);
  std::iota(identity.begin(), identity.end(), 0);
  EXPECT_EQ(closest, identity);
  for (double d : nearest_shape_hausdorff(*backend, T.view(), T.view(), closest)) EXPECT_EQ(d, 0.0);
  // Against another shape: the symmetric Hausdorff distance of the reference.
  const std::vector<double> d =
      nearest_shape_hausdorff(*backend, T.view(), T.view(), {1, 0, 0, 0, 0, 0});
  const double expected =
      geometry::chamfer_hausdorff_reference(shapes[0].cast<float>().cast<double>(),
                                            shapes[1].cast<float>().cast<double>())
          .hausdorff;
  EXPECT_NEAR(d[0], expected, 1e-6 * expected);
  EXPECT_THROW(nearest_shape_hausdorff(*backend, T.view(), T.view(), {0}), geometry::InputError);
  EXPECT_THROW(nearest_shape_hausdorff(*backend, T.view(), T.view(), {0, 0, 0, 0, 0, 9}),
               geometry::InputError);
}

TEST(Evaluate, PearsonAndSpearmanOnKnownVectors) {
  EXPECT_NEAR(pearson({1, 2, 3, 4, 5}, {3, 5, 7, 9, 11}), 1.0, 1e-15);
  EXPECT_NEAR(pearson({1, 2, 3, 4, 5}, {5, 4, 3, 2, 1}), -1.0, 1e-15);
  EXPECT_NEAR(pearson({1, 2, 3, 4}, {1, 3, 2, 4}), 0.8, 1e-15);
  // Spearman is Pearson of ranks: a monotone but non-linear relation gives 1.
  EXPECT_NEAR(spearman({1, 2, 3, 4, 5}, {1, 8, 27, 64, 1000}), 1.0, 1e-15);
  EXPECT_LT(pearson({1, 2, 3, 4, 5}, {1, 8, 27, 64, 1000}), 0.9);
  // Ties share the average rank: y ranks (1, 2, 3.5, 5, 3.5), rho = 8 / sqrt(10 * 9.5).
  EXPECT_EQ(average_ranks({5, 6, 7, 8, 7}), (std::vector<double>{1, 2, 3.5, 5, 3.5}));
  EXPECT_EQ(average_ranks({2, 2, 2}), (std::vector<double>{2, 2, 2}));
  EXPECT_NEAR(spearman({1, 2, 3, 4, 5}, {5, 6, 7, 8, 7}), 8.0 / std::sqrt(95.0), 1e-15);
  // Undefined cases are NaN, mismatched sizes an error.
  EXPECT_TRUE(std::isnan(pearson({1, 1, 1}, {1, 2, 3})));
  EXPECT_TRUE(std::isnan(spearman({4}, {2})));
  EXPECT_THROW(pearson({1, 2}, {1, 2, 3}), geometry::InputError);
}

// Paper appendix "Parametric Fitting": shapes made by the body model are fitted back exactly.
TEST(Evaluate, TemplateFitErrorIsZeroOnShapesOfTheBodyModelItself) {
  geometry::BodyFamilyOptions options;
  options.count = 4;
  options.vertices = 200;
  options.seed = 5;
  geometry::BodyModel model;
  const geometry::ShapeCollection data = geometry::make_body_family(options, &model);
  std::vector<MatrixX3d> shapes;
  std::vector<Eigen::VectorXd> own, other;
  for (std::int64_t s = 0; s < 3; ++s) {
    shapes.push_back(data.shapes.shape(s).cast<double>());
    own.push_back(data.params.row(s).transpose().cast<double>());
    other.push_back(data.params.row(3).transpose().cast<double>());
  }
  auto backend = cpu_backend();
  std::vector<geometry::BodyFit> fits;
  const std::vector<double> e_t = template_fit_errors(*backend, model, shapes, own, {}, 0, &fits);
  ASSERT_EQ(e_t.size(), 3u);
  ASSERT_EQ(fits.size(), 3u);
  // float32 rounding of the stored shapes and parameters (metres).
  for (double e : e_t) EXPECT_LT(e, 1e-5);
  // From another shape's parameters the fit ends between the two: the paper's balanced
  // regularizer (fit term = regularization term) pulls it towards the start, so e_t is about
  // half the starting shape's distance here, not 0.
  const std::vector<double> from_other = template_fit_errors(*backend, model, shapes, other);
  for (std::size_t s = 0; s < shapes.size(); ++s) {
    const MatrixX3d start = geometry::pose_body_params(model, other[s]);
    const double start_error = geometry::chamfer_hausdorff_reference(shapes[s], start).hausdorff;
    EXPECT_LT(from_other[s], 0.7 * start_error) << s;
    EXPECT_GT(from_other[s], 0.0) << s;
  }
  EXPECT_THROW(template_fit_errors(*backend, model, shapes, {own[0]}), geometry::InputError);
}

// One tiny Stage I run per test process (configs/tiny.toml on the small human collection).
const std::string& tiny_run() {
  static const std::string dir = [] {
    const fs::path run =
        fs::path(::testing::TempDir()) / ("arapd_learn_eval_run_" + std::to_string(::getpid()));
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

TEST(Evaluate, EvaluatesATinyRunWithTheExpectedCounts) {
  EvaluateOptions options;
  options.run_dir = tiny_run();
  options.samples = 10;
  options.et_samples = 4;
  options.optimize_iterations = 10;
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
  for (const Metric* m : {&ev.e_r, &ev.e_r_opt, &ev.e_t, &ev.d_w, &ev.d_n}) {
    EXPECT_TRUE(m->available) << m->reason;
    EXPECT_TRUE(std::isfinite(m->value));
    EXPECT_GE(m->value, 0.0);
  }
  EXPECT_LE(ev.e_r_opt.value, ev.e_r.value * 1.01);
  EXPECT_EQ(ev.e_r.count, ev.test_shapes);
  EXPECT_EQ(ev.d_w.count, 10);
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
  EXPECT_EQ(std::count(table.begin(), table.end(), '['), 2) << table;
  const nlohmann::json json = nlohmann::json::parse(evaluation_json({ev}, options));
  ASSERT_EQ(json["runs"].size(), 1u);
  const auto& run = json["runs"][0];
  EXPECT_EQ(run["samples"], 10);
  EXPECT_EQ(run["metrics"]["e_t"]["unit"], "mm");
  EXPECT_NEAR(run["metrics"]["d_W"]["value"].get<double>(), 100.0 * ev.d_w.value, 1e-9);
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

  // Bad input: not a run, an unknown checkpoint, an unknown backend.
  EvaluateOptions bad;
  bad.run_dir = (fs::path(tiny_run()) / "nowhere").string();
  EXPECT_THROW(evaluate(bad), geometry::InputError);
  bad.run_dir = tiny_run();
  bad.checkpoint = "round_99";
  EXPECT_THROW(evaluate(bad), geometry::InputError);
  bad.checkpoint.clear();
  bad.gpu_backend = "metal";
  EXPECT_THROW(evaluate(bad), geometry::InputError);
}

}  // namespace
}  // namespace arapd::learn
