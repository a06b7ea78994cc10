// Stage I of the implicit path through arapd-train's library entry (issue 18): a points dataset
// trains the PointNet++ encoder and the implicit decoder with configs/implicit-tiny.toml, then
// the latent diffusion on the codes; a killed run resumes to the uninterrupted one's state; the
// trained run samples codes and meshes their surfaces; a config of the other kind is refused.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "geometry/collection/point_collection.h"
#include "geometry/core/error.h"
#include "gpu/make_backend.h"
#include "learn/evaluation/evaluate.h"
#include "learn/learn_fixtures.h"
#include "learn/stages/checkpoint.h"
#include "learn/stages/model.h"
#include "learn/stages/train.h"

namespace arapd::learn {
namespace {
namespace fs = std::filesystem;

// small_human() sampled as point clouds of 256 points with normals, written once.
const std::string& small_human_points_dir() {
  static const std::string dir = [] {
    const fs::path path =
        testing::remove_at_exit(fs::path(::testing::TempDir()) /
                                ("arapd_learn_small_human_points_" + std::to_string(::getpid())));
    fs::remove_all(path);
    geometry::PointCollectionOptions options;
    options.points = 256;
    options.seed = 5;
    geometry::write_shape_collection(
        path.string(), geometry::make_point_collection(testing::small_human(), options));
    // As arapd-data points does: the source's other files (template.ply, body_model.json, the
    // skinning) come along, so the family generator can be checked and redrawn.
    for (const auto& entry : fs::directory_iterator(testing::small_human_dir()))
      if (!fs::exists(path / entry.path().filename()))
        fs::copy_file(entry.path(), path / entry.path().filename());
    return path.string();
  }();
  return dir;
}

std::string implicit_tiny() {
  return testing::source_path("configs/implicit-tiny.toml");
}

TrainOptions implicit_options(const fs::path& run, std::ostream& out) {
  TrainOptions options;
  options.config_path = implicit_tiny();
  options.data_dir = small_human_points_dir();
  options.run_dir = run.string();
  options.out = &out;
  return options;
}

using testing::read_log;

// Trains `options` until `stop_after` epochs (TrainingStopped, as a kill), then resumes that run
// to its end from its folder alone.
void kill_and_resume(TrainOptions options, int stop_after, std::ostream& out) {
  options.stop_after_epochs = stop_after;
  EXPECT_THROW(train(options), TrainingStopped);
  TrainOptions resumed = implicit_options(options.run_dir, out);
  resumed.resume = true;
  resumed.config_path.clear();
  resumed.data_dir.clear();
  train(resumed);
}

TEST(TrainImplicit, StageOneTrainsResumesAndMeshesSamples) {
  std::ostringstream out;
  const fs::path reference = testing::fresh_folder("_reference");
  const TrainSummary summary = train(implicit_options(reference, out));
  EXPECT_EQ(summary.autoencoder_epochs, 3);
  EXPECT_EQ(summary.diffusion_epochs, 3);
  EXPECT_GT(summary.sigma_data, 0.0);
  ASSERT_TRUE(fs::is_regular_file(reference / "checkpoints" / "stage1.pt"));
  EXPECT_NE(out.str().find("of 256 points with normals"), std::string::npos) << out.str();

  // One row per autoencoder epoch with the loss terms; the total is their weighted sum, and the
  // surface term falls from the geometric initialization's sphere.
  const Config config = read_config(implicit_tiny());
  std::vector<double> surface;
  for (const auto& row : read_log(reference)) {
    if (row.value("phase", "") != "autoencoder" || !row.contains("loss")) continue;
    const double total = row["loss"], s = row["surface"], e = row["eikonal"], n = row["normal"];
    EXPECT_GT(n, 0.0) << "normals are in the data: the normal term is on";
    ASSERT_TRUE(row.contains("distance")) << "implicit-tiny.toml sets distance_weight";
    const double t = row["distance"];
    EXPECT_GT(t, 0.0);
    EXPECT_NEAR(total,
                config.implicit.surface_weight * s + config.implicit.eikonal_weight * e +
                    config.implicit.normal_weight * n + config.implicit.distance_weight * t,
                1e-4 * total);
    surface.push_back(s);
  }
  ASSERT_EQ(surface.size(), 3u);
  EXPECT_LT(surface.back(), surface.front());

  // Killed inside the autoencoder epochs and inside the diffusion epochs, then resumed: the
  // same weights, codes, steps and random state as the uninterrupted run.
  for (int stop_after : {2, 4}) {
    const fs::path run = testing::fresh_folder("_" + std::to_string(stop_after));
    kill_and_resume(implicit_options(run, out), stop_after, out);
    RunState x =
        load_checkpoint((reference / "checkpoints" / "stage1.pt").string(), config, torch::kCPU);
    RunState y = load_checkpoint((run / "checkpoints" / "stage1.pt").string(), config, torch::kCPU);
    EXPECT_TRUE(testing::same_tensors(x.implicit->parameters(), y.implicit->parameters()));
    EXPECT_TRUE(testing::same_tensors(x.implicit->buffers(), y.implicit->buffers()));
    EXPECT_TRUE(testing::same_tensors(x.denoiser_ema->parameters(), y.denoiser_ema->parameters()));
    EXPECT_TRUE(torch::equal(x.codes, y.codes));
    EXPECT_EQ(x.step, y.step);
    EXPECT_TRUE(torch::equal(x.generator.get_state(), y.generator.get_state()));
    fs::remove_all(run);
  }

  // The trained run: codes reproducible by seed, surfaces meshed on the CPU backend inside the
  // run's box, the mesh path's calls refused by name, a too-small cloud refused.
  TrainedModel model = TrainedModel::load(reference.string());
  ASSERT_TRUE(model.is_implicit());
  const Eigen::MatrixXd codes = model.sample_codes(2, 7);
  EXPECT_EQ((codes - model.sample_codes(2, 7)).cwiseAbs().maxCoeff(), 0.0);
  const std::unique_ptr<gpu::Backend> cpu = gpu::make_backend(gpu::BackendKind::kCpu);
  const auto surfaces = model.decode_surfaces(codes, *cpu);
  ASSERT_EQ(surfaces.size(), 2u);
  for (const auto& s : surfaces) {
    ASSERT_GT(s.mesh.F.rows(), 0) << "the decoder's zero level set is empty";
    EXPECT_EQ(s.genus.size(), static_cast<std::size_t>(s.components));
    EXPECT_LT(s.evaluations, s.dense_samples);
    EXPECT_EQ(s.dense_samples, 33 * 33 * 33);  // implicit-tiny: (9 - 1) * 2^2 + 1 per axis
  }
  const geometry::ShapeCollection points =
      geometry::read_shape_collection(small_human_points_dir());
  const Eigen::MatrixXd encoded =
      model.encode_points({points.shapes.shape(points.split.train[0]).cast<double>()});
  EXPECT_LT((encoded.row(0) - model.training_codes().row(0)).cwiseAbs().maxCoeff(), 1e-5)
      << "encode_points of a training cloud is its stored code";
  EXPECT_THROW(model.encode_points({geometry::MatrixX3d::Zero(10, 3)}), geometry::InputError);
  EXPECT_THROW(model.decode(codes), geometry::InputError);
  EXPECT_THROW(model.template_mesh(), geometry::InputError);

  // arapd-eval's metrics on the implicit run: e_r on the 3 test clouds (exact point-to-surface
  // distances), d_W against fresh shapes of the family sampled as clouds, d_W train, d_n, e_t
  // and corr.
  EvaluateOptions eval;
  eval.run_dir = reference.string();
  eval.samples = 3;
  eval.reference_shapes = 5;
  eval.threads = 1;
  const Evaluation ev = evaluate(eval);
  EXPECT_TRUE(ev.implicit);
  EXPECT_EQ(ev.vertices, 256);
  ASSERT_TRUE(ev.e_r.available) << ev.e_r.reason;
  EXPECT_GT(ev.e_r.value, 0.0);
  EXPECT_LT(ev.e_r.value, 1.0);  // metres: inside the box
  EXPECT_GE(ev.e_r_max.value, ev.e_r.value);
  EXPECT_EQ(ev.e_r.count + ev.empty_reconstructions, ev.test_shapes);
  ASSERT_TRUE(ev.d_w.available) << ev.d_w.reason;
  EXPECT_EQ(ev.reference_shapes, 5);
  EXPECT_GT(ev.d_w.value, 0.0);
  EXPECT_TRUE(ev.d_w_train.available && ev.d_n.available);
  EXPECT_EQ(ev.d_n_per_shape.size(), 3u);
  // e_t: the body model fitted to each surface's g = 0, then measured against its mesh.
  ASSERT_TRUE(ev.e_t.available) << ev.e_t.reason;
  EXPECT_EQ(ev.e_t_per_shape.size(), 3u);
  EXPECT_GT(ev.e_t.value, 0.0);
  EXPECT_TRUE(std::isfinite(ev.e_t.value));
  // corr (Fig. 4(c)): Stage III's implicit r_deform of each fitted surface against its e_t, over
  // the surfaces the genus gate passes (a tiny run's may not: then unavailable, saying so).
  ASSERT_EQ(ev.r_deform.size(), ev.e_t_per_shape.size());
  std::int64_t scored = 0;
  for (const double r : ev.r_deform) {
    if (!std::isfinite(r)) continue;
    EXPECT_GT(r, 0.0);
    ++scored;
  }
  EXPECT_EQ(scored + ev.r_deform_gated, static_cast<std::int64_t>(ev.r_deform.size()));
  if (ev.pearson.available) {
    EXPECT_EQ(ev.pearson.count, scored);
    EXPECT_LE(std::abs(ev.pearson.value), 1.0 + 1e-12);
  } else {
    EXPECT_NE(ev.pearson.reason.find("genus gate"), std::string::npos) << ev.pearson.reason;
  }
  fs::remove_all(reference);
}

// Stages II and III of the implicit path (issue 19): --stage all runs a round of GenCorres' l_reg
// on p_sync codes and the genus-gated, path-deformed scores, logs their cost split, and a run
// killed between Stage II and Stage III resumes to the uninterrupted run's final state.
TEST(TrainImplicit, StageAllRunsTheRoundsAndResumes) {
  std::ostringstream out;
  const fs::path reference = testing::fresh_folder("_all");
  TrainOptions options = implicit_options(reference, out);
  options.stage = Stage::kAll;
  options.overrides = {"stages.rounds=1"};
  const TrainSummary summary = train(options);
  EXPECT_EQ(summary.completed_rounds, 1);
  ASSERT_TRUE(fs::is_regular_file(reference / "checkpoints" / "final.pt")) << out.str();
  int decoder_rows = 0, latent_rows = 0;
  for (const auto& row : read_log(reference)) {
    if (row.value("stage", "") == "II" && row.contains("epoch")) {
      ++decoder_rows;
      ASSERT_TRUE(row.contains("l_reg")) << row.dump();
      EXPECT_GT(row["l_reg"].get<double>(), 0.0);
      EXPECT_TRUE(std::isfinite(row["l_reg"].get<double>()));
      EXPECT_GT(row["regularizer_seconds"].get<double>(), 0.0);
      EXPECT_GE(row["skipped"].get<int>(), 0);
    }
    if (row.value("stage", "") == "III" && row.contains("epoch")) {
      ++latent_rows;
      const double w = row["mean_w"];
      EXPECT_GE(w, 0.0);
      EXPECT_LE(w, 1.0);
      EXPECT_GE(row["gated"].get<int>(), 0);
      EXPECT_GT(row["score_seconds"].get<double>(), 0.0);
      EXPECT_TRUE(std::isfinite(row["mean_r_deform"].get<double>()));
    }
    if (row.value("event", "") == "scored") EXPECT_GT(row["eta"].get<double>(), 0.0);
  }
  EXPECT_EQ(decoder_rows, 1);
  EXPECT_EQ(latent_rows, 1);

  // Killed after Stage II's epoch (3 + 3 Stage I epochs, then 1): resumed, the same final state.
  const fs::path run = testing::fresh_folder("_all_killed");
  TrainOptions killed = implicit_options(run, out);
  killed.stage = Stage::kAll;
  killed.overrides = options.overrides;
  kill_and_resume(killed, 7, out);
  const Config config = read_config((reference / "config.toml").string());
  RunState x =
      load_checkpoint((reference / "checkpoints" / "final.pt").string(), config, torch::kCPU);
  RunState y = load_checkpoint((run / "checkpoints" / "final.pt").string(), config, torch::kCPU);
  EXPECT_TRUE(testing::same_tensors(x.implicit->parameters(), y.implicit->parameters()));
  EXPECT_TRUE(testing::same_tensors(x.denoiser_ema->parameters(), y.denoiser_ema->parameters()));
  EXPECT_EQ(x.step, y.step);
  EXPECT_EQ(x.eta, y.eta);
  EXPECT_TRUE(torch::equal(x.generator.get_state(), y.generator.get_state()));
  fs::remove_all(run);
  fs::remove_all(reference);
}

// Table 2's baselines (issue 19): --variant SALD trains a VAE over the implicit decoder with
// SALD's sign-agnostic term and samples its prior; --variant GenCorres adds ARAPReg's l_reg on
// prior codes in its last epochs (the rounds' Stage II epochs), and a run killed inside those
// epochs resumes to the uninterrupted one.
TEST(TrainImplicit, SaldAndGenCorresTrainVaesAndSampleThePrior) {
  std::ostringstream out;
  const fs::path sald = testing::fresh_folder("_sald");
  TrainOptions options = implicit_options(sald, out);
  options.variant = "SALD";
  const TrainSummary summary = train(options);
  EXPECT_EQ(summary.autoencoder_epochs, 5);  // implicit-tiny's 3 + 2 rounds x 1 epoch
  EXPECT_EQ(summary.diffusion_epochs, 0);
  const Config config = read_config((sald / "config.toml").string());
  EXPECT_TRUE(config.autoencoder.variational);
  EXPECT_EQ(config.implicit.loss, ImplicitLoss::kSald);
  EXPECT_EQ(config.diffusion.generator, Generator::kPrior);
  int rows = 0;
  for (const auto& row : read_log(sald)) {
    EXPECT_NE(row.value("phase", ""), "diffusion") << "SALD has no latent model";
    if (row.value("phase", "") != "autoencoder" || !row.contains("loss")) continue;
    ++rows;
    const double total = row["loss"], d = row["sald_distance"], g = row["sald_derivative"];
    const double kl = row["kl"];
    EXPECT_GT(d, 0.0);
    EXPECT_GT(g, 0.0);
    EXPECT_GT(kl, 0.0);
    EXPECT_NEAR(total,
                d + config.implicit.sald_gradient_weight * g + config.autoencoder.kl_weight * kl,
                1e-4 * total);
    EXPECT_FALSE(row.contains("surface"));
  }
  EXPECT_EQ(rows, 5);
  // Prior samples mesh to surfaces; the codes are N(0, I) draws, not the training codes'.
  TrainedModel model = TrainedModel::load(sald.string());
  const Eigen::MatrixXd codes = model.sample_codes(2, 3);
  EXPECT_EQ((codes - model.sample_codes(2, 3)).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_GT(codes.cwiseAbs().maxCoeff(), 0.0);
  const std::unique_ptr<gpu::Backend> cpu = gpu::make_backend(gpu::BackendKind::kCpu);
  ASSERT_EQ(model.decode_surfaces(codes, *cpu).size(), 2u);
  fs::remove_all(sald);

  const fs::path reference = testing::fresh_folder("_gencorres");
  TrainOptions gencorres = implicit_options(reference, out);
  gencorres.variant = "GenCorres";
  gencorres.overrides = {"autoencoder.arap_samples=1"};
  train(gencorres);
  const Config gc = read_config((reference / "config.toml").string());
  EXPECT_EQ(gc.autoencoder.arap_epochs, 2);
  EXPECT_GT(gc.autoencoder.arap_weight, 0.0);
  std::vector<double> l_reg;
  for (const auto& row : read_log(reference))
    if (row.value("phase", "") == "autoencoder" && row.contains("l_reg")) {
      l_reg.push_back(row["l_reg"]);
      EXPECT_GE(row["skipped"].get<int>(), 0);
    }
  ASSERT_EQ(l_reg.size(), 5u);
  EXPECT_EQ(l_reg[0] + l_reg[1] + l_reg[2], 0.0) << "the VAE first fits the data alone";
  EXPECT_GT(l_reg[3], 0.0);
  EXPECT_GT(l_reg[4], 0.0);
  EXPECT_TRUE(std::isfinite(l_reg[4]));

  const fs::path run = testing::fresh_folder("_gencorres_killed");
  TrainOptions killed = implicit_options(run, out);
  killed.variant = "GenCorres";
  killed.overrides = gencorres.overrides;
  kill_and_resume(killed, 4, out);
  RunState x = load_checkpoint((reference / "checkpoints" / "stage1.pt").string(), gc, torch::kCPU);
  RunState y = load_checkpoint((run / "checkpoints" / "stage1.pt").string(), gc, torch::kCPU);
  EXPECT_TRUE(testing::same_tensors(x.implicit->parameters(), y.implicit->parameters()));
  EXPECT_TRUE(torch::equal(x.codes, y.codes));
  EXPECT_TRUE(torch::equal(x.generator.get_state(), y.generator.get_state()));
  fs::remove_all(run);
  fs::remove_all(reference);
}

// A points dataset with a mesh config and a mesh dataset with an implicit config are refused
// naming both, as is the mesh path's ARAPReg baseline on an implicit run; nothing is created.
TEST(TrainImplicit, RefusesTheOtherKindBeforeCreatingAnything) {
  std::ostringstream out;
  const fs::path run = testing::fresh_folder();
  auto expect_refused = [&](TrainOptions options, const std::vector<std::string>& needles) {
    try {
      train(options);
      ADD_FAILURE() << "accepted";
    } catch (const geometry::InputError& e) {
      for (const std::string& needle : needles)
        EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
    EXPECT_FALSE(fs::exists(run));
  };
  TrainOptions mesh_config = implicit_options(run, out);
  mesh_config.config_path = testing::source_path("configs/tiny.toml");
  expect_refused(mesh_config, {small_human_points_dir(), "tiny.toml", "kind is \"points\""});
  TrainOptions mesh_data = implicit_options(run, out);
  mesh_data.data_dir = testing::small_human_dir();
  expect_refused(mesh_data, {testing::small_human_dir(), "implicit-tiny.toml", "\"implicit\""});
  TrainOptions variant = implicit_options(run, out);
  variant.variant = "ARAPReg";
  expect_refused(variant, {"--variant ARAPReg", "SALD and GenCorres"});
}

}  // namespace
}  // namespace arapd::learn
