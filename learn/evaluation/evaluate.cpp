#include "learn/evaluation/evaluate.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <filesystem>
#include <limits>
#include <memory>
#include <numeric>
#include <optional>
#include <ostream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <omp.h>

#include "geometry/body/body_family.h"
#include "geometry/collection/shape_collection.h"
#include "geometry/core/error.h"
#include "geometry/io/read_mesh.h"
#include "geometry/mesh/adjacency.h"
#include "geometry/mesh/closest_point.h"
#include "geometry/mesh/sample_surface.h"
#include "gpu/r_deform.h"
#include "learn/common/placement.h"
#include "learn/common/tensor_convert.h"
#include "learn/evaluation/correlation.h"
#include "learn/evaluation/metrics.h"
#include "learn/evaluation/report.h"
#include "learn/stages/model.h"
#include "learn/stages/scoring.h"

namespace arapd::learn {
namespace fs = std::filesystem;
using geometry::Index;
using geometry::InputError;
using geometry::MatrixX3d;

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

double mean(const std::vector<double>& x) {
  return x.empty() ? std::numeric_limits<double>::quiet_NaN()
                   : std::accumulate(x.begin(), x.end(), 0.0) / static_cast<double>(x.size());
}

Metric unavailable(std::string reason) {
  Metric m;
  m.reason = std::move(reason);
  return m;
}

Metric available(double value, std::int64_t count, double seconds) {
  Metric m;
  m.available = true;
  m.value = value;
  m.count = count;
  m.seconds = seconds;
  return m;
}

// Batches of at most `chunk` rows, so a decoder's activations stay bounded at N = 2000.
std::vector<MatrixX3d> decode_in_chunks(TrainedModel& model, const Eigen::MatrixXd& codes,
                                        Eigen::Index chunk = 128) {
  std::vector<MatrixX3d> out;
  out.reserve(static_cast<std::size_t>(codes.rows()));
  for (Eigen::Index begin = 0; begin < codes.rows(); begin += chunk) {
    const Eigen::Index rows = std::min(chunk, codes.rows() - begin);
    for (auto& shape : model.decode(codes.middleRows(begin, rows))) out.push_back(std::move(shape));
  }
  return out;
}

Eigen::MatrixXd encode_in_chunks(TrainedModel& model, const std::vector<MatrixX3d>& shapes,
                                 std::size_t chunk = 128) {
  Eigen::MatrixXd codes(static_cast<Eigen::Index>(shapes.size()), model.latent_dim());
  for (std::size_t begin = 0; begin < shapes.size(); begin += chunk) {
    const std::size_t end = std::min(shapes.size(), begin + chunk);
    const std::vector<MatrixX3d> part(shapes.begin() + begin, shapes.begin() + end);
    codes.middleRows(static_cast<Eigen::Index>(begin), static_cast<Eigen::Index>(end - begin)) =
        model.encode(part);
  }
  return codes;
}

// A progress line, behind the run's name.
void say(const EvaluateOptions& options, const std::string& line) {
  if (options.progress) *options.progress << "[" + options.run_dir + "] " + line << std::endl;
}

// What the metrics of one evaluation read: the run, its data and the kernel backend.
struct EvaluatedRun {
  std::unique_ptr<gpu::Backend> backend;
  TrainedModel model;
  geometry::ShapeCollection data;
  geometry::ShapeStack training;  // the run's training shapes, in training_codes' order
};

// Loads the run, its data and the kernel backend where options.gpu_backend places them, checks
// that they belong together, and fills ev's run fields.
EvaluatedRun open_run(const EvaluateOptions& options, Evaluation& ev) {
  const auto phase = Clock::now();
  const Placement placement = decide_placement(options.gpu_backend);
  say(options, placement.why);
  std::unique_ptr<gpu::Backend> backend = make_kernel_backend(placement);
  ev.backend = backend->name() + " (" + backend->device_name() + ")";
  TrainedModel model = TrainedModel::load(options.run_dir, placement, options.checkpoint);
  ev.checkpoint = options.checkpoint;
  if (ev.checkpoint.empty())
    ev.checkpoint = fs::is_regular_file(fs::path(options.run_dir) / "checkpoints" / "final.pt")
                        ? "final"
                        : "stage1";
  ev.provenance.path = model.checkpoint_path();
  ev.provenance.bytes = fs::file_size(ev.provenance.path);
  {
    // file_clock to system_clock without C++20's clock_cast: the offset between the two now.
    const auto written = fs::last_write_time(ev.provenance.path);
    const auto as_system = std::chrono::time_point_cast<std::chrono::system_clock::duration>(
        written - fs::file_time_type::clock::now() + std::chrono::system_clock::now());
    const std::time_t t = std::chrono::system_clock::to_time_t(as_system);
    std::tm utc{};
    gmtime_r(&t, &utc);
    char text[32];
    std::strftime(text, sizeof text, "%Y-%m-%dT%H:%M:%SZ", &utc);
    ev.provenance.modified_utc = text;
  }
  const TrainedModel::Provenance held = model.provenance();
  ev.provenance.phase = held.phase;
  ev.provenance.round = held.round;
  ev.provenance.epoch = held.epoch;
  ev.provenance.step = held.step;
  ev.data_dir = !options.data_dir.empty() ? options.data_dir : model.data_dir();
  if (ev.data_dir.empty())
    throw InputError("--run '" + options.run_dir +
                     "': run.json records no data folder; pass --data DIR");
  geometry::ShapeCollection data = geometry::read_shape_collection(ev.data_dir);
  const bool points = data.manifest.kind == geometry::CollectionKind::kPoints;
  if (model.is_implicit() != points)
    throw InputError("--data '" + ev.data_dir + "': manifest.json kind is \"" +
                     (points ? "points" : "mesh") + "\", but the run is " +
                     (model.is_implicit() ? "of the implicit path (it trained on point clouds)"
                                          : "a mesh run (it trained on kind \"mesh\")"));
  ev.implicit = model.is_implicit();
  if (ev.implicit) {
    if (options.grid_levels >= 0) model.set_grid_levels(options.grid_levels);
    const ImplicitConfig& c = model.config().implicit;
    ev.min_component_fraction = c.min_component_fraction;
    ev.grid_levels = c.grid_levels;
    ev.grid_samples = (c.grid_coarse - 1) * (1 << c.grid_levels) + 1;
  }
  if (!ev.implicit && data.shapes.num_points != model.num_vertices())
    throw InputError("--data '" + ev.data_dir + "': vertices.npy has " +
                     std::to_string(data.shapes.num_points) + " vertices per shape, the run's " +
                     "template has " + std::to_string(model.num_vertices()));
  const std::vector<std::int64_t>& train_indices = model.train_indices();
  for (std::int64_t i : train_indices)
    if (i < 0 || i >= data.shapes.num_shapes)
      throw InputError("--data '" + ev.data_dir + "': the run trained on shape " +
                       std::to_string(i) + ", vertices.npy has " +
                       std::to_string(data.shapes.num_shapes) + " shapes (another dataset?)");
  ev.units = data.manifest.units;
  ev.paper_units = ev.units == "m";
  ev.train_shapes = static_cast<std::int64_t>(train_indices.size());
  ev.test_shapes = static_cast<std::int64_t>(data.split.test.size());
  // Vertices of the template, or points per cloud of an implicit run's data.
  ev.vertices = ev.implicit ? data.shapes.num_points : model.num_vertices();
  geometry::ShapeStack training(ev.train_shapes, ev.vertices);
  for (std::int64_t j = 0; j < ev.train_shapes; ++j)
    training.shape(j) = data.shapes.shape(train_indices[static_cast<std::size_t>(j)]);
  ev.load_seconds = seconds_since(phase);
  say(options, "loaded checkpoint " + ev.checkpoint + ", data " + ev.data_dir + " (" +
                   std::to_string(ev.train_shapes) + " train, " + std::to_string(ev.test_shapes) +
                   " test shapes of " + std::to_string(ev.vertices) +
                   (ev.implicit ? " points" : " vertices") + ", units " + ev.units +
                   "), kernels on " + ev.backend + " in " + fixed(ev.load_seconds, 2) + " s");

  for (std::int64_t i : data.split.test)
    if (std::find(train_indices.begin(), train_indices.end(), i) != train_indices.end()) {
      say(options, "warning: test shape " + std::to_string(i) +
                       " was trained on (split.json differs from the run's training split)");
      break;
    }
  return EvaluatedRun{std::move(backend), std::move(model), std::move(data), std::move(training)};
}

// e_r: test shapes through the encoder and decoder, then with latent optimization.
void measure_reconstruction(const EvaluateOptions& options, EvaluatedRun& run, Evaluation& ev) {
  const geometry::ShapeCollection& data = run.data;
  if (data.split.test.empty()) {
    ev.e_r = unavailable("split.json of '" + ev.data_dir + "' has no test shapes");
    ev.e_r_opt = ev.e_r;
    return;
  }
  std::vector<MatrixX3d> test;
  for (std::int64_t i : data.split.test) test.push_back(data.shapes.shape(i).cast<double>());
  auto phase = Clock::now();
  const Eigen::MatrixXd codes = encode_in_chunks(run.model, test);
  const std::vector<MatrixX3d> reconstructed = decode_in_chunks(run.model, codes);
  ev.e_r = available(mean_vertex_error(reconstructed, test), ev.test_shapes, seconds_since(phase));
  ev.e_r_max = available(max_vertex_error(reconstructed, test), ev.test_shapes, 0.0);
  say(options, "e_r: " + std::to_string(ev.test_shapes) + " test shapes in " +
                   fixed(ev.e_r.seconds, 2) + " s");
  if (options.optimize_iterations == 0) {
    ev.e_r_opt = unavailable("latent optimization off (0 iterations)");
    return;
  }
  // The rate is relative to the spread of the training codes, so one default serves every
  // latent scale.
  const Eigen::MatrixXd train_codes = run.model.training_codes();
  const Eigen::MatrixXd centred = train_codes.rowwise() - train_codes.colwise().mean();
  const double spread =
      centred.size() > 0 ? std::sqrt(centred.squaredNorm() / double(centred.size())) : 0.0;
  ev.optimize_lr = options.optimize_lr * (spread > 0 ? spread : 1.0);
  phase = Clock::now();
  const Eigen::MatrixXd optimized =
      run.model.optimize_codes(test, options.optimize_iterations, ev.optimize_lr);
  ev.e_r_opt = available(mean_vertex_error(decode_in_chunks(run.model, optimized), test),
                         ev.test_shapes, seconds_since(phase));
  say(options, "e_r opt: " + std::to_string(options.optimize_iterations) +
                   " Adam steps on the test codes in " + fixed(ev.e_r_opt.seconds, 2) + " s");
}

// OpenMP threads for the kernels of a scope (`threads`, 0 = all cores), restored after it.
class KernelThreads {
 public:
  explicit KernelThreads(int threads) : saved_(omp_get_max_threads()) {
    omp_set_num_threads(threads > 0 ? threads
                                    : std::max(1, int(std::thread::hardware_concurrency())));
  }
  ~KernelThreads() { omp_set_num_threads(saved_); }
  KernelThreads(const KernelThreads&) = delete;
  KernelThreads& operator=(const KernelThreads&) = delete;

 private:
  int saved_;
};

// d_W's reference set: R fresh shapes of the dataset's family, from its generator (paper
// Sec. 4: the training distribution "resampled for evaluation"), or why there is none. The
// generator is rebuilt from the manifest and must give back the dataset's template exactly.
// (For `human` with motion poses the frames are spread evenly over the clip for any count, so
// the poses of a fresh draw interleave the training ones; its shape parameters are new draws.)
Metric draw_reference(const EvaluateOptions& options, const EvaluatedRun& run, Evaluation& ev,
                      geometry::ShapeStack& reference,
                      geometry::TriMesh* reference_template = nullptr) {
  if (options.reference_shapes == 0) return unavailable("--reference is 0");
  const auto phase = Clock::now();
  geometry::BodyFamilyOptions family;
  // An implicit run's points dataset keeps its source's template.ply beside the clouds.
  geometry::TriMesh mine = run.data.template_mesh;
  try {
    if (ev.implicit) mine = geometry::read_mesh((fs::path(ev.data_dir) / "template.ply").string());
    family = geometry::family_options(run.data.manifest, static_cast<Index>(mine.V.rows()));
  } catch (const InputError& e) {
    return unavailable(std::string("no generator for a fresh reference set: ") + e.what());
  }
  family.count = options.reference_shapes;
  family.seed = options.reference_seed != 0 ? options.reference_seed : family.seed + 1;
  const geometry::ShapeCollection drawn = geometry::make_body_family(family);
  const geometry::TriMesh& theirs = drawn.template_mesh;
  const bool same = mine.V.rows() == theirs.V.rows() && mine.F.rows() == theirs.F.rows() &&
                    mine.F == theirs.F && (mine.V - theirs.V).cwiseAbs().maxCoeff() <= 1e-6;
  if (!same)
    return unavailable("the " + run.data.manifest.family +
                       " generator rebuilt from manifest.json gives another template than "
                       "template.ply (other options than the manifest records?)");
  reference = drawn.shapes;
  if (reference_template) *reference_template = theirs;
  ev.reference_shapes = family.count;
  ev.reference_seed = family.seed;
  ev.reference_seconds = seconds_since(phase);
  Metric m;
  m.available = true;
  return m;
}

// d_W train: generated shapes against the run's training shapes (its cost and OT times start
// ev's); the result's `closest` are d_n's and e_t's nearest training shapes.
WassersteinResult measure_d_w_train(EvaluatedRun& run, const geometry::ShapeStack& generated,
                                    Evaluation& ev) {
  const auto phase = Clock::now();
  WassersteinResult w = wasserstein_distance(*run.backend, generated.view(), run.training.view());
  ev.d_w_train = available(w.distance, generated.num_shapes, seconds_since(phase));
  ev.cost_matrix_seconds = w.cost_seconds;
  ev.ot_seconds = w.ot_seconds;
  return w;
}

// d_W against a fresh reference set and against the training shapes, and d_n against the
// closest training shapes (by Chamfer) of the latter's cost matrix; returns those closest shapes
// (indices into run.training), which e_t starts from.
std::vector<Index> measure_distribution(const EvaluateOptions& options, EvaluatedRun& run,
                                        const geometry::ShapeStack& generated, Evaluation& ev) {
  const KernelThreads threads(options.threads);
  const WassersteinResult w = measure_d_w_train(run, generated, ev);
  say(options, "d_W train: " + std::to_string(ev.samples) + " x " +
                   std::to_string(ev.train_shapes) + " Chamfer costs in " +
                   fixed(w.cost_seconds, 2) + " s, exact OT in " + fixed(w.ot_seconds, 2) + " s");

  auto phase = Clock::now();
  geometry::ShapeStack reference;
  ev.d_w = draw_reference(options, run, ev, reference);
  if (ev.d_w.available) {
    const WassersteinResult r =
        wasserstein_distance(*run.backend, generated.view(), reference.view());
    ev.d_w = available(r.distance, ev.samples, seconds_since(phase));
    ev.cost_matrix_seconds += r.cost_seconds;
    ev.ot_seconds += r.ot_seconds;
    say(options, "d_W: " + std::to_string(ev.reference_shapes) + " fresh " +
                     run.data.manifest.family + " shapes (seed " +
                     std::to_string(ev.reference_seed) + ") drawn in " +
                     fixed(ev.reference_seconds, 2) + " s; " + std::to_string(ev.samples) + " x " +
                     std::to_string(ev.reference_shapes) + " Chamfer costs in " +
                     fixed(r.cost_seconds, 2) + " s, exact OT in " + fixed(r.ot_seconds, 2) + " s");
  } else {
    say(options, "d_W n/a: " + ev.d_w.reason);
  }

  phase = Clock::now();
  ev.d_n_per_shape =
      nearest_shape_hausdorff(*run.backend, generated.view(), run.training.view(), w.closest);
  ev.d_n = available(mean(ev.d_n_per_shape), ev.samples, seconds_since(phase));
  say(options, "d_n: " + std::to_string(ev.samples) + " Hausdorff distances in " +
                   fixed(ev.d_n.seconds, 2) + " s");
  return w.closest;
}

// r_deform of the shapes (decoded from codes, K by d) as Stage III scores them: the run's
// scoring options (p_c replaced by `p_c` when given), against the training shapes closest in
// latent space.
std::vector<float> deformation_scores(EvaluatedRun& run, const Eigen::MatrixXd& codes,
                                      const std::vector<MatrixX3d>& shapes, std::int64_t vertices,
                                      std::optional<double> p_c = std::nullopt) {
  const geometry::ShapeStack stack = to_shape_stack(shapes);
  geometry::RDeformOptions scoring = run.model.config().scoring.r_deform;
  if (p_c) scoring.p_c = *p_c;
  return gpu::r_deform(
      *run.backend, stack.view(), run.training.view(),
      latent_neighbours(matrix_to_tensor(codes, torch::kCPU),
                        matrix_to_tensor(run.model.training_codes(), torch::kCPU), scoring.top_k,
                        /*exclude_self=*/false),
      geometry::adjacency(run.model.template_mesh().F, static_cast<Index>(vertices)), scoring);
}

void score_deformations(EvaluatedRun& run, const Eigen::MatrixXd& codes,
                        const std::vector<MatrixX3d>& shapes, Evaluation& ev) {
  if (shapes.empty()) return;
  const auto phase = Clock::now();
  const std::vector<float> r = deformation_scores(run, codes, shapes, ev.vertices);
  ev.r_deform.assign(r.begin(), r.end());
  ev.r_deform_seconds = seconds_since(phase);
}

// Fig. 4(b): the correlation of r_deform with e_t as r_deform's percentile p_c varies, on the
// same samples and fits.
void sweep_percentile(const EvaluateOptions& options, EvaluatedRun& run,
                      const Eigen::MatrixXd& codes, const std::vector<MatrixX3d>& shapes,
                      Evaluation& ev) {
  if (options.pc_sweep.empty() || !ev.pearson.available) return;
  for (double p_c : options.pc_sweep) {
    const std::vector<float> r = deformation_scores(run, codes, shapes, ev.vertices, p_c);
    const std::vector<double> scores(r.begin(), r.end());
    ev.pc_sweep.push_back(
        {p_c, pearson(scores, ev.e_t_per_shape), spearman(scores, ev.e_t_per_shape)});
    say(options, "corr at p_c " + fixed(p_c, 1) + ": Pearson " +
                     fixed(ev.pc_sweep.back().pearson, 3) + ", Spearman " +
                     fixed(ev.pc_sweep.back().spearman, 3));
  }
}

// e_t of the real test shapes, fitted as the generated ones: what e_t is for shapes the body
// model made.
Metric test_shape_fit_error(const EvaluateOptions& options, EvaluatedRun& run,
                            const geometry::BodyModel& body) {
  const geometry::ShapeCollection& data = run.data;
  if (data.split.test.empty()) return unavailable("no test shapes");
  const auto phase = Clock::now();
  geometry::ShapeStack test(static_cast<std::int64_t>(data.split.test.size()),
                            data.shapes.num_points);
  std::vector<geometry::MatrixX3d> test_shapes;
  for (std::size_t t = 0; t < data.split.test.size(); ++t) {
    test.shape(static_cast<std::int64_t>(t)) = data.shapes.shape(data.split.test[t]);
    test_shapes.push_back(data.shapes.shape(data.split.test[t]).cast<double>());
  }
  const std::vector<Index> nearest = closest_columns(run.backend->chamfer_hausdorff(
      test.view(), run.training.view(), geometry::ChamferMeasure::kChamfer));
  const std::vector<std::int64_t>& train_indices = run.model.train_indices();
  std::vector<Eigen::VectorXd> test_init;
  for (const Index j : nearest)
    test_init.push_back(
        data.params.row(train_indices[static_cast<std::size_t>(j)]).transpose().cast<double>());
  const std::vector<double> errors =
      template_fit_errors(*run.backend, body, test_shapes, test_init, options.fit, options.threads);
  return available(mean(errors), static_cast<std::int64_t>(errors.size()), seconds_since(phase));
}

// e_t: fit the body model to the shapes from the parameters of their closest training shapes
// (closest[s], indices into run.training).
void measure_template_fits(const EvaluateOptions& options, EvaluatedRun& run,
                           const std::vector<MatrixX3d>& shapes, const std::vector<Index>& closest,
                           Evaluation& ev) {
  const geometry::ShapeCollection& data = run.data;
  const std::int64_t K = static_cast<std::int64_t>(shapes.size());
  const fs::path model_file = fs::path(ev.data_dir) / "body_model.json";
  if (K == 0) {
    ev.e_t = unavailable("--et-samples is 0");
    return;
  }
  if (!fs::is_regular_file(model_file)) {
    ev.e_t = unavailable("the dataset has no body model (no " + model_file.string() +
                         "; family \"" + data.manifest.family + "\")");
    return;
  }
  const geometry::BodyModel body = geometry::read_body_model(ev.data_dir);
  const Index P = geometry::num_body_params(body);
  if (data.params.cols() != P || data.params.rows() != data.shapes.num_shapes)
    throw InputError("--data '" + ev.data_dir + "': params.npy is " +
                     std::to_string(data.params.rows()) + " by " +
                     std::to_string(data.params.cols()) + ", the body model needs " +
                     std::to_string(data.shapes.num_shapes) + " by " + std::to_string(P));
  const std::vector<std::int64_t>& train_indices = run.model.train_indices();
  std::vector<Eigen::VectorXd> init;
  for (std::int64_t s = 0; s < K; ++s) {
    const std::int64_t shape = train_indices[static_cast<std::size_t>(closest[s])];
    init.push_back(data.params.row(shape).transpose().cast<double>());
  }
  say(options, "e_t: fitting the body model to " + std::to_string(K) + " shapes ...");
  const auto phase = Clock::now();
  std::vector<geometry::BodyFit> fits;
  ev.e_t_per_shape =
      template_fit_errors(*run.backend, body, shapes, init, options.fit, options.threads, &fits);
  ev.e_t = available(mean(ev.e_t_per_shape), K, seconds_since(phase));
  ev.seconds_per_fit = ev.e_t.seconds / static_cast<double>(K);
  for (const auto& fit : fits) ev.fit_iterations.push_back(fit.iterations);
  say(options, "e_t: " + std::to_string(K) + " fits in " + fixed(ev.e_t.seconds, 2) + " s (" +
                   fixed(ev.seconds_per_fit, 3) + " s per shape)");
  ev.e_t_test = test_shape_fit_error(options, run, body);
}

// corr: r_deform against e_t (paper Fig. 4).
void measure_correlation(Evaluation& ev) {
  const std::int64_t K = ev.et_samples;
  if (!ev.e_t.available) {
    ev.pearson = unavailable("needs e_t (" + ev.e_t.reason + ")");
  } else if (K < 3) {
    ev.pearson = unavailable("needs at least 3 e_t samples, have " + std::to_string(K));
  } else {
    const double p = pearson(ev.r_deform, ev.e_t_per_shape);
    const double s = spearman(ev.r_deform, ev.e_t_per_shape);
    if (std::isfinite(p) && std::isfinite(s)) {
      ev.pearson = available(p, K, ev.r_deform_seconds);
      ev.spearman = available(s, K, ev.r_deform_seconds);
    } else {
      ev.pearson = unavailable("r_deform or e_t is constant over the samples");
    }
  }
  if (!ev.pearson.available) ev.spearman = ev.pearson;
}

// ---- The implicit path (issue 18) ----
// An implicit run's shapes are its decoder's surfaces, meshed per code (coarse-to-fine marching
// cubes on the kernel backend, TrainedModel::decode_surfaces); its data are point clouds. The
// metrics keep their meaning with shapes as point sets (docs/evaluation.md):
//   e_r   mean over the test clouds of the mean EXACT distance from each test point (an
//         area-uniform sample of the true surface) to the reconstructed surface
//         (geometry/mesh/closest_point.h): the distance of the true surface to the
//         reconstruction, as the mesh e_r's per-vertex distance is, without a sampling floor on
//         the reconstruction's side (the reverse direction would measure against 2048 points,
//         whose spacing, ~1 cm on a body, would dominate a mm-scale error);
//   d_W, d_W train, d_n  as the mesh path's, with each generated surface represented by as many
//         area-uniform samples as the data's clouds have points, and each fresh reference shape
//         of the family generator sampled the same way;
//   e_t   the body model fitted to g(., z) = 0 itself (paper appendix "Implicit Surface
//         Fitting"; measure_implicit_fits), then the symmetric Hausdorff distance between the
//         fit and the meshed surface, exact from each one's vertices to the other's surface;
//   corr  Stage III's implicit r_deform (issue 19) against e_t over the surfaces the genus gate
//         passes (measure_implicit_correlation).

// Area-uniform samples (count points each, seed + s for shape s) of meshes; the indices of the
// meshes that have faces go to `kept`.
geometry::ShapeStack sample_meshes(const std::vector<geometry::TriMesh>& meshes, std::int64_t count,
                                   std::uint64_t seed, std::vector<std::size_t>* kept = nullptr) {
  std::vector<std::size_t> with_faces;
  for (std::size_t s = 0; s < meshes.size(); ++s)
    if (meshes[s].F.rows() > 0) with_faces.push_back(s);
  geometry::ShapeStack out(static_cast<std::int64_t>(with_faces.size()), count);
  for (std::size_t k = 0; k < with_faces.size(); ++k) {
    geometry::SampleSurfaceOptions o;
    o.seed = seed + with_faces[k];
    out.shape(static_cast<std::int64_t>(k)) =
        geometry::sample_surface(meshes[with_faces[k]], count, o).P.cast<float>();
  }
  if (kept) *kept = with_faces;
  return out;
}

void measure_implicit_reconstruction(const EvaluateOptions& options, EvaluatedRun& run,
                                     Evaluation& ev) {
  ev.e_r_opt = unavailable(
      "latent optimization is the mesh path's protocol (not built for "
      "implicit runs)");
  const geometry::ShapeCollection& data = run.data;
  if (data.split.test.empty()) {
    ev.e_r = unavailable("split.json of '" + ev.data_dir + "' has no test shapes");
    return;
  }
  const auto phase = Clock::now();
  std::vector<MatrixX3d> test;
  for (std::int64_t i : data.split.test) test.push_back(data.shapes.shape(i).cast<double>());
  const auto surfaces = run.model.decode_surfaces(run.model.encode_points(test), *run.backend);
  double sum = 0.0, worst = 0.0;
  std::int64_t meshed = 0;
  for (std::size_t t = 0; t < test.size(); ++t) {
    ev.genus0_reconstructions += surfaces[t].is_sphere_like();
    ev.dropped_test_components += surfaces[t].dropped_components;
    if (surfaces[t].mesh.F.rows() == 0) continue;
    double shape_sum = 0.0;
    for (const auto& c : geometry::closest_points_on_mesh(surfaces[t].mesh, test[t])) {
      shape_sum += c.distance;
      worst = std::max(worst, c.distance);
    }
    sum += shape_sum / static_cast<double>(test[t].rows());
    ++meshed;
  }
  ev.empty_reconstructions = ev.test_shapes - meshed;
  if (meshed == 0) {
    ev.e_r = unavailable("every test reconstruction is empty (g has no zero in the run's box)");
    return;
  }
  ev.e_r = available(sum / static_cast<double>(meshed), meshed, seconds_since(phase));
  ev.e_r_max = available(worst, meshed, 0.0);
  say(options, "e_r: " + std::to_string(meshed) + " test clouds reconstructed and measured in " +
                   fixed(ev.e_r.seconds, 2) + " s" +
                   (ev.empty_reconstructions > 0 ? " (" + std::to_string(ev.empty_reconstructions) +
                                                       " empty surfaces left out)"
                                                 : std::string()));
}

// The generated surfaces that have faces (indices into the sampled codes) and, for each, the
// closest training shape (index into run.training) by the Chamfer cost of d_W train.
struct MeshedSamples {
  std::vector<std::size_t> kept;
  std::vector<Index> closest;
};

MeshedSamples measure_implicit_distribution(const EvaluateOptions& options, EvaluatedRun& run,
                                            const std::vector<geometry::TriMesh>& surfaces,
                                            Evaluation& ev) {
  const KernelThreads threads(options.threads);
  MeshedSamples out;
  const geometry::ShapeStack generated =
      sample_meshes(surfaces, ev.vertices, ev.seed + 1, &out.kept);
  if (generated.num_shapes == 0) {
    ev.d_w = ev.d_w_train = ev.d_n = unavailable("every generated surface is empty");
    return out;
  }
  const WassersteinResult w = measure_d_w_train(run, generated, ev);
  out.closest = w.closest;
  auto phase = Clock::now();
  ev.d_n_per_shape =
      nearest_shape_hausdorff(*run.backend, generated.view(), run.training.view(), w.closest);
  ev.d_n = available(mean(ev.d_n_per_shape), generated.num_shapes, seconds_since(phase));

  phase = Clock::now();
  geometry::ShapeStack reference_meshes;
  geometry::TriMesh reference_template;
  ev.d_w = draw_reference(options, run, ev, reference_meshes, &reference_template);
  if (!ev.d_w.available) {
    say(options, "d_W n/a: " + ev.d_w.reason);
    return out;
  }
  std::vector<geometry::TriMesh> meshes(static_cast<std::size_t>(reference_meshes.num_shapes));
  for (std::int64_t r = 0; r < reference_meshes.num_shapes; ++r)
    meshes[static_cast<std::size_t>(r)] = {reference_meshes.shape(r).cast<double>(),
                                           reference_template.F};
  const geometry::ShapeStack reference =
      sample_meshes(meshes, ev.vertices, ev.reference_seed * 7919);
  const WassersteinResult r =
      wasserstein_distance(*run.backend, generated.view(), reference.view());
  ev.d_w = available(r.distance, generated.num_shapes, seconds_since(phase));
  ev.cost_matrix_seconds += r.cost_seconds;
  ev.ot_seconds += r.ot_seconds;
  say(options, "d_W: " + std::to_string(generated.num_shapes) + " surfaces x " +
                   std::to_string(ev.reference_shapes) + " fresh " + run.data.manifest.family +
                   " shapes, " + std::to_string(ev.vertices) + " samples each, in " +
                   fixed(ev.d_w.seconds, 2) + " s");
  return out;
}

// The largest exact distance from a vertex of `a` to the surface of `b`, and from `b`'s to
// `a`'s: the symmetric Hausdorff distance of the two surfaces, as far as their vertices see.
double vertex_surface_hausdorff(const geometry::TriMesh& a, const geometry::TriMesh& b) {
  double worst = 0.0;
  for (const auto& c : geometry::closest_points_on_mesh(b, a.V))
    worst = std::max(worst, c.distance);
  for (const auto& c : geometry::closest_points_on_mesh(a, b.V))
    worst = std::max(worst, c.distance);
  return worst;
}

// e_t of an implicit run (paper appendix "Implicit Surface Fitting"): the body model fitted to
// g(., z) = 0 of the first K non-empty surfaces from the closest training shape's parameters
// (sum over the model's vertices of g^2 plus lambda times the distance to those parameters,
// geometry::fit_body_model_to_implicit, Gauss-Newton with the mesh path's options), then the
// symmetric vertex-to-surface Hausdorff distance between the fitted body and the meshed surface.
void measure_implicit_fits(const EvaluateOptions& options, EvaluatedRun& run,
                           const Eigen::MatrixXd& codes,
                           const std::vector<geometry::TriMesh>& surfaces,
                           const MeshedSamples& meshed, Evaluation& ev) {
  const fs::path model_file = fs::path(ev.data_dir) / "body_model.json";
  if (ev.et_samples == 0) {
    ev.e_t = unavailable("--et-samples is 0");
    return;
  }
  if (!fs::is_regular_file(model_file)) {
    ev.e_t = unavailable("the dataset has no body model (no " + model_file.string() + ")");
    return;
  }
  if (meshed.closest.empty()) {
    ev.e_t = unavailable("every generated surface is empty");
    return;
  }
  const geometry::BodyModel body = geometry::read_body_model(ev.data_dir);
  const Index P = geometry::num_body_params(body);
  if (run.data.params.cols() != P)
    throw InputError("--data '" + ev.data_dir + "': params.npy has " +
                     std::to_string(run.data.params.cols()) + " columns, the body model needs " +
                     std::to_string(P));
  const std::size_t K =
      std::min<std::size_t>(static_cast<std::size_t>(ev.et_samples), meshed.kept.size());
  say(options, "e_t: fitting the body model to " + std::to_string(K) + " implicit surfaces ...");
  const auto phase = Clock::now();
  const std::vector<std::int64_t>& train_indices = run.model.train_indices();
  for (std::size_t k = 0; k < K; ++k) {
    const std::size_t s = meshed.kept[k];
    const std::int64_t shape = train_indices[static_cast<std::size_t>(meshed.closest[k])];
    const Eigen::VectorXd init = run.data.params.row(shape).transpose().cast<double>();
    const geometry::BodyFit fit = geometry::fit_body_model_to_implicit(
        body, run.model.implicit_function(codes.row(static_cast<Eigen::Index>(s)).transpose()),
        init, options.fit);
    ev.e_t_per_shape.push_back(vertex_surface_hausdorff({fit.vertices, body.mesh.F}, surfaces[s]));
    ev.fit_iterations.push_back(fit.iterations);
  }
  ev.e_t = available(mean(ev.e_t_per_shape), static_cast<std::int64_t>(K), seconds_since(phase));
  ev.seconds_per_fit = ev.e_t.seconds / static_cast<double>(K);
  say(options, "e_t: " + std::to_string(K) + " fits in " + fixed(ev.e_t.seconds, 2) + " s (" +
                   fixed(ev.seconds_per_fit, 3) + " s per surface)");
}

// corr of an implicit run (paper Fig. 4(c), and 4(d) with --pc-sweep): Stage III's r_deform
// (TrainedModel::implicit_deformation_scores: the closest training shape carried onto each
// surface) against e_t, over the fitted surfaces that pass the genus gate (a gated surface has
// no score: w = 0 in training; counted in r_deform_gated, its r_deform entry NaN).
void measure_implicit_correlation(const EvaluateOptions& options, EvaluatedRun& run,
                                  const Eigen::MatrixXd& codes, const MeshedSamples& meshed,
                                  Evaluation& ev) {
  if (!ev.e_t.available) {
    ev.pearson = ev.spearman = unavailable("needs e_t (" + ev.e_t.reason + ")");
    return;
  }
  const std::size_t K = ev.e_t_per_shape.size();
  Eigen::MatrixXd fitted(static_cast<Eigen::Index>(K), codes.cols());
  for (std::size_t k = 0; k < K; ++k)
    fitted.row(static_cast<Eigen::Index>(k)) = codes.row(static_cast<Eigen::Index>(meshed.kept[k]));
  std::vector<double> p_cs{run.model.config().scoring.r_deform.p_c};
  p_cs.insert(p_cs.end(), options.pc_sweep.begin(), options.pc_sweep.end());
  say(options,
      "r_deform: carrying the closest training shape onto " + std::to_string(K) + " surfaces ...");
  const auto phase = Clock::now();
  const std::vector<std::vector<double>> scores =
      run.model.implicit_deformation_scores(fitted, *run.backend, p_cs);
  ev.r_deform_seconds = seconds_since(phase);
  ev.r_deform = scores[0];
  const auto correlate = [&](const std::vector<double>& r, double* p, double* s) {
    std::vector<double> x, y;
    for (std::size_t k = 0; k < K; ++k)
      if (std::isfinite(r[k])) {
        x.push_back(r[k]);
        y.push_back(ev.e_t_per_shape[k]);
      }
    *p = x.size() >= 3 ? pearson(x, y) : std::numeric_limits<double>::quiet_NaN();
    *s = x.size() >= 3 ? spearman(x, y) : std::numeric_limits<double>::quiet_NaN();
    return static_cast<std::int64_t>(x.size());
  };
  double p = 0, s = 0;
  const std::int64_t scored = correlate(scores[0], &p, &s);
  ev.r_deform_gated = static_cast<std::int64_t>(K) - scored;
  if (std::isfinite(p) && std::isfinite(s)) {
    ev.pearson = available(p, scored, ev.r_deform_seconds);
    ev.spearman = available(s, scored, ev.r_deform_seconds);
  } else {
    ev.pearson = ev.spearman =
        unavailable("fewer than 3 fitted surfaces pass the genus gate (" + std::to_string(scored) +
                    "), or r_deform / e_t is constant over them");
  }
  say(options, "r_deform of " + std::to_string(scored) + " surfaces (" +
                   std::to_string(ev.r_deform_gated) + " gated) in " +
                   fixed(ev.r_deform_seconds, 2) + " s");
  if (!ev.pearson.available) return;
  for (std::size_t k = 1; k < p_cs.size(); ++k) {
    double pk = 0, sk = 0;
    correlate(scores[k], &pk, &sk);
    ev.pc_sweep.push_back({p_cs[k], pk, sk});
  }
}

void evaluate_implicit(const EvaluateOptions& options, EvaluatedRun& run, Evaluation& ev) {
  measure_implicit_reconstruction(options, run, ev);
  const auto phase = Clock::now();
  const Eigen::MatrixXd codes = run.model.sample_codes(ev.samples, ev.seed, options.sampler_steps);
  std::vector<geometry::TriMesh> meshes;
  for (Eigen::Index begin = 0; begin < codes.rows(); begin += 16) {
    const Eigen::Index rows = std::min<Eigen::Index>(16, codes.rows() - begin);
    for (auto& s : run.model.decode_surfaces(codes.middleRows(begin, rows), *run.backend)) {
      ev.genus0_surfaces += s.is_sphere_like();
      ev.empty_surfaces += s.mesh.F.rows() == 0;
      ev.dropped_sample_components += s.dropped_components;
      ev.decoder_evaluations += s.evaluations;
      meshes.push_back(std::move(s.mesh));
    }
    say(options, "meshed " + std::to_string(meshes.size()) + " / " + std::to_string(ev.samples) +
                     " sampled surfaces");
  }
  ev.sample_seconds = seconds_since(phase);
  say(options, "sampled and meshed " + std::to_string(ev.samples) + " surfaces in " +
                   fixed(ev.sample_seconds, 2) + " s: " + std::to_string(ev.genus0_surfaces) +
                   " one closed genus-0 component, " + std::to_string(ev.empty_surfaces) +
                   " empty");
  const MeshedSamples meshed = measure_implicit_distribution(options, run, meshes, ev);
  measure_implicit_fits(options, run, codes, meshes, meshed, ev);
  ev.e_t_test =
      unavailable("the test shapes are point clouds, which the body model is not fitted to");
  measure_implicit_correlation(options, run, codes, meshed, ev);
}

}  // namespace

Evaluation evaluate(const EvaluateOptions& options) {
  const auto start = Clock::now();
  if (options.samples < 1)
    throw InputError("--samples is " + std::to_string(options.samples) + ", expected >= 1");
  if (options.reference_shapes < 0)
    throw InputError("--reference is " + std::to_string(options.reference_shapes) +
                     ", expected >= 0");
  for (double p_c : options.pc_sweep)
    if (!(p_c > 0 && p_c < 100))
      throw InputError("--pc-sweep: p_c " + fixed(p_c, 3) + " is outside (0, 100)");
  if (options.optimize_iterations < 0 || !(options.optimize_lr > 0))
    throw InputError("latent optimization: iterations must be >= 0 and the rate > 0");

  Evaluation ev;
  ev.run_dir = options.run_dir;
  ev.seed = options.seed;
  ev.samples = options.samples;
  ev.et_samples = options.et_samples < 0 ? std::min<std::int64_t>(options.samples, 200)
                                         : std::min(options.et_samples, options.samples);
  EvaluatedRun run = open_run(options, ev);
  if (ev.implicit) {
    evaluate_implicit(options, run, ev);
    ev.seconds = seconds_since(start);
    say(options, "done in " + fixed(ev.seconds, 2) + " s");
    return ev;
  }
  measure_reconstruction(options, run, ev);

  // Generated shapes.
  const auto phase = Clock::now();
  const Eigen::MatrixXd codes = run.model.sample_codes(ev.samples, ev.seed, options.sampler_steps);
  const std::vector<MatrixX3d> generated = decode_in_chunks(run.model, codes);
  ev.sample_seconds = seconds_since(phase);
  say(options, "sampled and decoded " + std::to_string(ev.samples) + " shapes in " +
                   fixed(ev.sample_seconds, 2) + " s");
  const std::vector<Index> closest =
      measure_distribution(options, run, to_shape_stack(generated), ev);

  // r_deform, e_t and corr on the first K.
  const std::int64_t K = ev.et_samples;
  const std::vector<MatrixX3d> first(generated.begin(), generated.begin() + K);
  score_deformations(run, codes.topRows(K), first, ev);
  measure_template_fits(options, run, first, closest, ev);
  measure_correlation(ev);
  sweep_percentile(options, run, codes.topRows(K), first, ev);
  ev.seconds = seconds_since(start);
  say(options, "done in " + fixed(ev.seconds, 2) + " s");
  return ev;
}

}  // namespace arapd::learn
