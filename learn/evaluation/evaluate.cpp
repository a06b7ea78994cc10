#include "learn/evaluation/evaluate.h"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <numeric>
#include <ostream>
#include <sstream>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "geometry/body/body_family.h"
#include "geometry/collection/shape_collection.h"
#include "geometry/core/error.h"
#include "geometry/kernels/optimal_transport.h"
#include "geometry/mesh/adjacency.h"
#include "gpu/make_backend.h"
#include "gpu/r_deform.h"
#include "learn/stages/model.h"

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

std::string fixed(double value, int digits = 3) {
  char text[64];
  std::snprintf(text, sizeof text, "%.*f", digits, value);
  return text;
}

}  // namespace

// ---- metric math ----

double mean_vertex_error(const std::vector<MatrixX3d>& a, const std::vector<MatrixX3d>& b) {
  if (a.empty() || a.size() != b.size())
    throw InputError("mean_vertex_error: " + std::to_string(a.size()) + " and " +
                     std::to_string(b.size()) + " shapes, expected the same non-zero count");
  double sum = 0;
  std::int64_t count = 0;
  for (std::size_t s = 0; s < a.size(); ++s) {
    if (a[s].rows() != b[s].rows() || a[s].rows() == 0)
      throw InputError("mean_vertex_error: shape " + std::to_string(s) + " has " +
                       std::to_string(a[s].rows()) + " and " + std::to_string(b[s].rows()) +
                       " vertices, expected the same non-zero count");
    sum += (a[s] - b[s]).rowwise().norm().sum();
    count += a[s].rows();
  }
  return sum / static_cast<double>(count);
}

geometry::ShapeStack to_shape_stack(const std::vector<MatrixX3d>& shapes) {
  const std::int64_t n = shapes.empty() ? 0 : shapes.front().rows();
  geometry::ShapeStack stack(static_cast<std::int64_t>(shapes.size()), n);
  for (std::size_t s = 0; s < shapes.size(); ++s) {
    if (shapes[s].rows() != n)
      throw InputError("to_shape_stack: shape " + std::to_string(s) + " has " +
                       std::to_string(shapes[s].rows()) + " points, shape 0 has " +
                       std::to_string(n));
    stack.shape(static_cast<std::int64_t>(s)) = shapes[s].cast<float>();
  }
  return stack;
}

std::vector<Index> closest_columns(const geometry::RowMatrixXd& cost) {
  std::vector<Index> closest(static_cast<std::size_t>(cost.rows()), 0);
  for (Eigen::Index i = 0; i < cost.rows(); ++i) {
    Eigen::Index j = 0;
    cost.row(i).minCoeff(&j);  // first minimum: ties go to the lower column
    closest[static_cast<std::size_t>(i)] = static_cast<Index>(j);
  }
  return closest;
}

std::vector<std::vector<Index>> closest_codes(const Eigen::MatrixXd& codes,
                                              const Eigen::MatrixXd& reference) {
  if (reference.rows() == 0 || codes.cols() != reference.cols())
    throw InputError("closest_codes: " + std::to_string(reference.rows()) +
                     " reference codes of dimension " + std::to_string(reference.cols()) +
                     " for codes of dimension " + std::to_string(codes.cols()));
  std::vector<std::vector<Index>> closest(static_cast<std::size_t>(codes.rows()));
  for (Eigen::Index i = 0; i < codes.rows(); ++i) {
    Eigen::Index j = 0;
    (reference.rowwise() - codes.row(i)).rowwise().squaredNorm().minCoeff(&j);
    closest[static_cast<std::size_t>(i)] = {static_cast<Index>(j)};
  }
  return closest;
}

double wasserstein_distance(const geometry::RowMatrixXd& cost) {
  geometry::OptimalTransportOptions options;
  options.want_plan = false;
  return geometry::optimal_transport(cost, options).cost;
}

WassersteinResult wasserstein_distance(gpu::Backend& backend,
                                       const geometry::ShapeStackView& generated,
                                       const geometry::ShapeStackView& training) {
  if (generated.num_shapes < 1 || training.num_shapes < 1)
    throw InputError("d_W: " + std::to_string(generated.num_shapes) + " generated and " +
                     std::to_string(training.num_shapes) +
                     " training shapes, expected at least one of each");
  WassersteinResult result;
  auto start = Clock::now();
  result.cost = backend.chamfer_hausdorff(generated, training, geometry::ChamferMeasure::kChamfer);
  result.cost_seconds = seconds_since(start);
  start = Clock::now();
  geometry::OptimalTransportOptions options;
  options.want_plan = false;
  const geometry::OptimalTransport ot = geometry::optimal_transport(result.cost, options);
  result.ot_seconds = seconds_since(start);
  result.distance = ot.cost;
  result.ot_rounds = ot.rounds;
  result.closest = closest_columns(result.cost);
  return result;
}

std::vector<double> nearest_shape_hausdorff(gpu::Backend& backend,
                                            const geometry::ShapeStackView& generated,
                                            const geometry::ShapeStackView& training,
                                            const std::vector<Index>& closest) {
  if (static_cast<std::int64_t>(closest.size()) != generated.num_shapes)
    throw InputError("d_n: " + std::to_string(closest.size()) + " closest indices for " +
                     std::to_string(generated.num_shapes) + " generated shapes");
  std::vector<geometry::ShapePair> pairs(closest.size());
  for (std::size_t s = 0; s < closest.size(); ++s) {
    if (closest[s] < 0 || closest[s] >= training.num_shapes)
      throw InputError("d_n: closest index " + std::to_string(closest[s]) + " of shape " +
                       std::to_string(s) + " is outside the " +
                       std::to_string(training.num_shapes) + " training shapes");
    pairs[s] = {static_cast<Index>(s), closest[s]};
  }
  std::vector<double> hausdorff;
  hausdorff.reserve(pairs.size());
  if (pairs.empty()) return hausdorff;
  for (const auto& r : backend.chamfer_hausdorff(generated, training, pairs))
    hausdorff.push_back(r.hausdorff);
  return hausdorff;
}

// Paper appendix "Parametric Fitting of SMPL and SMAL Models", "Mesh Fitting": e_t is the
// Hausdorff distance between a synthetic shape and its reconstruction by the body model.
std::vector<double> template_fit_errors(gpu::Backend& backend, const geometry::BodyModel& model,
                                        const std::vector<MatrixX3d>& shapes,
                                        const std::vector<Eigen::VectorXd>& init,
                                        const geometry::BodyFitOptions& options, int threads,
                                        std::vector<geometry::BodyFit>* fits) {
  if (init.size() != shapes.size())
    throw InputError("e_t: " + std::to_string(init.size()) + " initial parameter vectors for " +
                     std::to_string(shapes.size()) + " shapes");
  std::vector<geometry::BodyFit> result(shapes.size());
  std::exception_ptr error;
  const int count = threads > 0 ? threads : omp_get_max_threads();
  const auto num_shapes = static_cast<std::int64_t>(shapes.size());
  // fit_body_model parallelizes its finite-difference Jacobian over parameters, but its LM
  // solves and evaluations are serial: with at least as many shapes as threads, one shape per
  // thread keeps every core busy, and the fits' own regions then run serially inside (nested
  // OpenMP regions are inactive by default), so threads are never oversubscribed. With fewer
  // shapes than threads the fits run one after another, each on all threads.
  const bool across_shapes = num_shapes >= count && count > 1;
#pragma omp parallel for schedule(dynamic, 1) num_threads(count) if (across_shapes)
  for (std::int64_t s = 0; s < num_shapes; ++s) {
    try {
      result[static_cast<std::size_t>(s)] = geometry::fit_body_model(
          model, shapes[static_cast<std::size_t>(s)], init[static_cast<std::size_t>(s)], options);
    } catch (...) {
#pragma omp critical(arapd_template_fit_error)
      if (!error) error = std::current_exception();
    }
  }
  if (error) std::rethrow_exception(error);
  std::vector<MatrixX3d> fitted;
  fitted.reserve(result.size());
  for (const auto& fit : result) fitted.push_back(fit.vertices);
  const geometry::ShapeStack a = to_shape_stack(shapes);
  const geometry::ShapeStack b = to_shape_stack(fitted);
  std::vector<Index> same(shapes.size());
  std::iota(same.begin(), same.end(), 0);
  std::vector<double> e_t = nearest_shape_hausdorff(backend, a.view(), b.view(), same);
  if (fits) *fits = std::move(result);
  return e_t;
}

std::vector<double> average_ranks(const std::vector<double>& x) {
  std::vector<std::size_t> order(x.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&x](std::size_t a, std::size_t b) { return x[a] < x[b]; });
  std::vector<double> ranks(x.size());
  for (std::size_t first = 0; first < order.size();) {
    std::size_t last = first;
    while (last + 1 < order.size() && x[order[last + 1]] == x[order[first]]) ++last;
    // Ranks first+1 .. last+1 share their average.
    const double rank = 0.5 * static_cast<double>(first + last) + 1.0;
    for (std::size_t k = first; k <= last; ++k) ranks[order[k]] = rank;
    first = last + 1;
  }
  return ranks;
}

double pearson(const std::vector<double>& x, const std::vector<double>& y) {
  if (x.size() != y.size())
    throw InputError("correlation: " + std::to_string(x.size()) + " and " +
                     std::to_string(y.size()) + " values, expected the same count");
  const double nan = std::numeric_limits<double>::quiet_NaN();
  if (x.size() < 2) return nan;
  const double mx = mean(x), my = mean(y);
  double sxy = 0, sxx = 0, syy = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    sxy += (x[i] - mx) * (y[i] - my);
    sxx += (x[i] - mx) * (x[i] - mx);
    syy += (y[i] - my) * (y[i] - my);
  }
  if (sxx <= 0 || syy <= 0) return nan;
  return sxy / std::sqrt(sxx * syy);
}

double spearman(const std::vector<double>& x, const std::vector<double>& y) {
  if (x.size() != y.size())
    throw InputError("correlation: " + std::to_string(x.size()) + " and " +
                     std::to_string(y.size()) + " values, expected the same count");
  return pearson(average_ranks(x), average_ranks(y));
}

// ---- one run ----

Evaluation evaluate(const EvaluateOptions& options) {
  const auto start = Clock::now();
  auto say = [&options](const std::string& line) {
    if (options.progress) *options.progress << line << std::endl;
  };
  if (options.samples < 1)
    throw InputError("--samples is " + std::to_string(options.samples) + ", expected >= 1");
  if (options.optimize_iterations < 0 || !(options.optimize_lr > 0))
    throw InputError("latent optimization: iterations must be >= 0 and the rate > 0");
  gpu::BackendKind kind;
  try {
    kind = gpu::parse_backend_kind(options.gpu_backend);
  } catch (const std::invalid_argument& e) {
    throw InputError(std::string("--gpu-backend: ") + e.what());
  }

  Evaluation ev;
  ev.run_dir = options.run_dir;
  ev.seed = options.seed;
  ev.samples = options.samples;
  ev.et_samples = options.et_samples < 0 ? std::min<std::int64_t>(options.samples, 200)
                                         : std::min(options.et_samples, options.samples);
  const std::string tag = "[" + options.run_dir + "] ";

  // Load the run, its data and the kernel backend.
  auto phase = Clock::now();
  std::unique_ptr<gpu::Backend> backend;
  try {
    backend = gpu::make_backend(kind);
  } catch (const std::runtime_error& e) {
    throw InputError("--gpu-backend " + options.gpu_backend + ": " + e.what());
  }
  ev.backend = backend->name() + " (" + backend->device_name() + ")";
  TrainedModel model = TrainedModel::load(options.run_dir, options.gpu_backend, options.checkpoint);
  ev.checkpoint = options.checkpoint;
  if (ev.checkpoint.empty())
    ev.checkpoint = fs::is_regular_file(fs::path(options.run_dir) / "checkpoints" / "final.pt")
                        ? "final"
                        : "stage1";
  ev.data_dir = !options.data_dir.empty() ? options.data_dir : model.data_dir();
  if (ev.data_dir.empty())
    throw InputError("--run '" + options.run_dir +
                     "': run.json records no data folder; pass --data DIR");
  const geometry::ShapeCollection data = geometry::read_shape_collection(ev.data_dir);
  if (data.manifest.kind != geometry::CollectionKind::kMesh)
    throw InputError("--data '" + ev.data_dir +
                     "': manifest.json kind is \"points\"; arapd-eval evaluates mesh runs "
                     "(the implicit path is not built)");
  if (data.shapes.num_points != model.num_vertices())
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
  ev.vertices = model.num_vertices();
  geometry::ShapeStack training(ev.train_shapes, ev.vertices);
  for (std::int64_t j = 0; j < ev.train_shapes; ++j)
    training.shape(j) = data.shapes.shape(train_indices[static_cast<std::size_t>(j)]);
  ev.load_seconds = seconds_since(phase);
  say(tag + "loaded checkpoint " + ev.checkpoint + ", data " + ev.data_dir + " (" +
      std::to_string(ev.train_shapes) + " train, " + std::to_string(ev.test_shapes) +
      " test shapes of " + std::to_string(ev.vertices) + " vertices, units " + ev.units +
      "), kernels on " + ev.backend + " in " + fixed(ev.load_seconds, 2) + " s");

  for (std::int64_t i : data.split.test)
    if (std::find(train_indices.begin(), train_indices.end(), i) != train_indices.end()) {
      say(tag + "warning: test shape " + std::to_string(i) +
          " was trained on (split.json differs from the run's training split)");
      break;
    }

  // e_r: test shapes through the encoder and decoder, then with latent optimization.
  if (data.split.test.empty()) {
    ev.e_r = unavailable("split.json of '" + ev.data_dir + "' has no test shapes");
    ev.e_r_opt = ev.e_r;
  } else {
    std::vector<MatrixX3d> test;
    for (std::int64_t i : data.split.test) test.push_back(data.shapes.shape(i).cast<double>());
    phase = Clock::now();
    const Eigen::MatrixXd codes = encode_in_chunks(model, test);
    ev.e_r = available(mean_vertex_error(decode_in_chunks(model, codes), test), ev.test_shapes,
                       seconds_since(phase));
    say(tag + "e_r: " + std::to_string(ev.test_shapes) + " test shapes in " +
        fixed(ev.e_r.seconds, 2) + " s");
    if (options.optimize_iterations == 0) {
      ev.e_r_opt = unavailable("latent optimization off (0 iterations)");
    } else {
      // The rate is relative to the spread of the training codes, so one default serves every
      // latent scale.
      const Eigen::MatrixXd train_codes = model.training_codes();
      const Eigen::MatrixXd centred = train_codes.rowwise() - train_codes.colwise().mean();
      const double spread =
          centred.size() > 0 ? std::sqrt(centred.squaredNorm() / double(centred.size())) : 0.0;
      ev.optimize_lr = options.optimize_lr * (spread > 0 ? spread : 1.0);
      phase = Clock::now();
      const Eigen::MatrixXd optimized =
          model.optimize_codes(test, options.optimize_iterations, ev.optimize_lr);
      ev.e_r_opt = available(mean_vertex_error(decode_in_chunks(model, optimized), test),
                             ev.test_shapes, seconds_since(phase));
      say(tag + "e_r opt: " + std::to_string(options.optimize_iterations) +
          " Adam steps on the test codes in " + fixed(ev.e_r_opt.seconds, 2) + " s");
    }
  }

  // Generated shapes.
  phase = Clock::now();
  const Eigen::MatrixXd codes = model.sample_codes(ev.samples, ev.seed, options.sampler_steps);
  const std::vector<MatrixX3d> generated = decode_in_chunks(model, codes);
  const geometry::ShapeStack generated_stack = to_shape_stack(generated);
  ev.sample_seconds = seconds_since(phase);
  say(tag + "sampled and decoded " + std::to_string(ev.samples) + " shapes in " +
      fixed(ev.sample_seconds, 2) + " s");

  // d_W and the closest training shapes (by Chamfer) of d_n and e_t.
  phase = Clock::now();
  const WassersteinResult w =
      wasserstein_distance(*backend, generated_stack.view(), training.view());
  ev.d_w = available(w.distance, ev.samples, seconds_since(phase));
  ev.cost_matrix_seconds = w.cost_seconds;
  ev.ot_seconds = w.ot_seconds;
  say(tag + "d_W: " + std::to_string(ev.samples) + " x " + std::to_string(ev.train_shapes) +
      " Chamfer costs in " + fixed(w.cost_seconds, 2) + " s, exact OT in " +
      fixed(w.ot_seconds, 2) + " s");

  phase = Clock::now();
  ev.d_n_per_shape =
      nearest_shape_hausdorff(*backend, generated_stack.view(), training.view(), w.closest);
  ev.d_n = available(mean(ev.d_n_per_shape), ev.samples, seconds_since(phase));
  say(tag + "d_n: " + std::to_string(ev.samples) + " Hausdorff distances in " +
      fixed(ev.d_n.seconds, 2) + " s");

  // r_deform of the first K shapes against the training shape closest in latent space.
  const std::int64_t K = ev.et_samples;
  const std::vector<MatrixX3d> first(generated.begin(), generated.begin() + K);
  if (K > 0) {
    phase = Clock::now();
    const geometry::ShapeStack first_stack = to_shape_stack(first);
    const std::vector<float> r = gpu::r_deform(
        *backend, first_stack.view(), training.view(),
        closest_codes(codes.topRows(K), model.training_codes()),
        geometry::adjacency(model.template_mesh().F, static_cast<Index>(ev.vertices)));
    ev.r_deform.assign(r.begin(), r.end());
    ev.r_deform_seconds = seconds_since(phase);
  }

  // e_t: fit the body model from the closest training shape's parameters.
  const fs::path model_file = fs::path(ev.data_dir) / "body_model.json";
  if (K == 0) {
    ev.e_t = unavailable("--et-samples is 0");
  } else if (!fs::is_regular_file(model_file)) {
    ev.e_t = unavailable("the dataset has no body model (no " + model_file.string() +
                         "; family \"" + data.manifest.family + "\")");
  } else {
    const geometry::BodyModel body = geometry::read_body_model(ev.data_dir);
    const Index P = geometry::num_body_params(body);
    if (data.params.cols() != P || data.params.rows() != data.shapes.num_shapes)
      throw InputError("--data '" + ev.data_dir + "': params.npy is " +
                       std::to_string(data.params.rows()) + " by " +
                       std::to_string(data.params.cols()) + ", the body model needs " +
                       std::to_string(data.shapes.num_shapes) + " by " + std::to_string(P));
    std::vector<Eigen::VectorXd> init;
    for (std::int64_t s = 0; s < K; ++s) {
      const std::int64_t shape = train_indices[static_cast<std::size_t>(w.closest[s])];
      init.push_back(data.params.row(shape).transpose().cast<double>());
    }
    say(tag + "e_t: fitting the body model to " + std::to_string(K) + " shapes ...");
    phase = Clock::now();
    std::vector<geometry::BodyFit> fits;
    ev.e_t_per_shape =
        template_fit_errors(*backend, body, first, init, options.fit, options.threads, &fits);
    ev.e_t = available(mean(ev.e_t_per_shape), K, seconds_since(phase));
    ev.seconds_per_fit = ev.e_t.seconds / static_cast<double>(K);
    for (const auto& fit : fits) ev.fit_iterations.push_back(fit.iterations);
    say(tag + "e_t: " + std::to_string(K) + " fits in " + fixed(ev.e_t.seconds, 2) + " s (" +
        fixed(ev.seconds_per_fit, 3) + " s per shape)");
    // The same protocol on the real test shapes: what e_t is for shapes the model made.
    if (!data.split.test.empty()) {
      phase = Clock::now();
      geometry::ShapeStack test(static_cast<std::int64_t>(data.split.test.size()), ev.vertices);
      std::vector<geometry::MatrixX3d> test_shapes;
      for (std::size_t t = 0; t < data.split.test.size(); ++t) {
        test.shape(static_cast<std::int64_t>(t)) = data.shapes.shape(data.split.test[t]);
        test_shapes.push_back(data.shapes.shape(data.split.test[t]).cast<double>());
      }
      const std::vector<Index> nearest = closest_columns(backend->chamfer_hausdorff(
          test.view(), training.view(), geometry::ChamferMeasure::kChamfer));
      std::vector<Eigen::VectorXd> test_init;
      for (const Index j : nearest)
        test_init.push_back(
            data.params.row(train_indices[static_cast<std::size_t>(j)]).transpose().cast<double>());
      const std::vector<double> errors =
          template_fit_errors(*backend, body, test_shapes, test_init, options.fit, options.threads);
      ev.e_t_test =
          available(mean(errors), static_cast<std::int64_t>(errors.size()), seconds_since(phase));
    } else {
      ev.e_t_test = unavailable("no test shapes");
    }
  }

  // corr: r_deform against e_t (paper Fig. 4).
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
  ev.seconds = seconds_since(start);
  say(tag + "done in " + fixed(ev.seconds, 2) + " s");
  return ev;
}

// ---- reports ----

double report_scale(const Evaluation& evaluation, const std::string& metric) {
  if (!evaluation.paper_units) return 1.0;
  if (metric == "e_r" || metric == "e_r_opt" || metric == "e_t" || metric == "e_t_test")
    return 1000.0;
  if (metric == "d_W" || metric == "d_n") return 100.0;
  return 1.0;
}

std::string report_unit(const Evaluation& evaluation, const std::string& metric) {
  if (metric == "pearson" || metric == "spearman") return "";
  if (!evaluation.paper_units) return evaluation.units;
  return report_scale(evaluation, metric) == 1000.0 ? "mm" : "cm";
}

namespace {

std::string cell(const Metric& m, double scale) {
  if (!m.available) return "n/a";
  char text[64];
  std::snprintf(text, sizeof text, "%.3g", m.value * scale);
  return text;
}

std::string run_name(const std::string& run_dir) {
  fs::path path(run_dir);
  if (path.filename().empty()) path = path.parent_path();
  return path.filename().string();
}

void pad(std::ostringstream& out, const std::string& text, std::size_t width, bool left = false) {
  if (left) out << text;
  for (std::size_t i = text.size(); i < width; ++i) out << ' ';
  if (!left) out << text;
}

}  // namespace

std::string format_table(const std::vector<Evaluation>& evaluations) {
  std::ostringstream out;
  if (evaluations.empty()) return "";
  const Evaluation& head = evaluations.front();
  const char* keys[] = {"e_r", "e_r_opt", "e_t", "d_W", "d_n"};
  const char* labels[] = {"e_r", "e_r opt", "e_t", "d_W", "d_n"};
  std::vector<std::string> header = {"run"};
  for (int k = 0; k < 5; ++k)
    header.push_back(std::string(labels[k]) + " (" + report_unit(head, keys[k]) + ")");
  header.push_back("corr P/S");
  std::vector<std::vector<std::string>> rows;
  for (const Evaluation& ev : evaluations) {
    const bool same_units = ev.units == head.units;
    std::vector<std::string> row = {run_name(ev.run_dir) + " [" + ev.checkpoint + "]"};
    const Metric* metrics[] = {&ev.e_r, &ev.e_r_opt, &ev.e_t, &ev.d_w, &ev.d_n};
    for (int k = 0; k < 5; ++k) {
      std::string text = cell(*metrics[k], report_scale(ev, keys[k]));
      if (!same_units && metrics[k]->available) text += " " + report_unit(ev, keys[k]);
      row.push_back(text);
    }
    row.push_back(ev.pearson.available
                      ? fixed(ev.pearson.value, 2) + "/" + fixed(ev.spearman.value, 2)
                      : "n/a");
    rows.push_back(row);
  }
  std::vector<std::size_t> width(header.size());
  for (std::size_t c = 0; c < header.size(); ++c) {
    width[c] = header[c].size();
    for (const auto& row : rows) width[c] = std::max(width[c], row[c].size());
  }
  auto line = [&](const std::vector<std::string>& cells) {
    for (std::size_t c = 0; c < cells.size(); ++c) {
      if (c > 0) out << "  ";
      pad(out, cells[c], width[c], c == 0);
    }
    out << "\n";
  };
  line(header);
  std::size_t total = 2 * (header.size() - 1);
  for (std::size_t w : width) total += w;
  out << std::string(total, '-') << "\n";
  for (const auto& row : rows) line(row);
  // What the numbers are: the protocol in one place under the table.
  out << "N = " << head.samples << " samples (seed " << head.seed << ") for d_W and d_n; e_t and "
      << "corr (Pearson/Spearman of r_deform with e_t) over the first " << head.et_samples << ".\n";
  for (const Evaluation& ev : evaluations)
    out << run_name(ev.run_dir) << ": checkpoint " << ev.checkpoint << ", " << ev.train_shapes
        << " training shapes, e_r over " << ev.test_shapes << " test shapes, data " << ev.data_dir
        << "\n";
  for (const Evaluation& ev : evaluations)
    if (ev.e_t_test.available)
      out << run_name(ev.run_dir) << ": e_t of the " << ev.e_t_test.count
          << " real test shapes (same fit): "
          << fixed(ev.e_t_test.value * report_scale(ev, "e_t"), 2) << " " << report_unit(ev, "e_t")
          << "\n";
  if (!head.paper_units)
    out << "units: the data's (\"" << head.units
        << "\"; mm/cm are used only for datasets in metres).\n";
  for (const Evaluation& ev : evaluations) {
    const std::pair<const char*, const Metric*> notes[] = {
        {"e_r", &ev.e_r}, {"e_t", &ev.e_t}, {"corr", &ev.pearson}};
    for (const auto& [name, metric] : notes)
      if (!metric->available)
        out << run_name(ev.run_dir) << ": " << name << " n/a: " << metric->reason << "\n";
  }
  return out.str();
}

std::string evaluation_json(const std::vector<Evaluation>& evaluations,
                            const EvaluateOptions& options) {
  using nlohmann::json;
  json runs = json::array();
  for (const Evaluation& ev : evaluations) {
    json metrics;
    const std::pair<const char*, const Metric*> all[] = {
        {"e_r", &ev.e_r},           {"e_r_opt", &ev.e_r_opt},  {"e_t", &ev.e_t},
        {"d_W", &ev.d_w},           {"d_n", &ev.d_n},          {"pearson", &ev.pearson},
        {"spearman", &ev.spearman}, {"e_t_test", &ev.e_t_test}};
    for (const auto& [name, m] : all) {
      json entry = {{"available", m->available},
                    {"count", m->count},
                    {"seconds", m->seconds},
                    {"unit", report_unit(ev, name)}};
      if (m->available) {
        entry["value"] = m->value * report_scale(ev, name);
        entry["value_data_units"] = m->value;
      } else {
        entry["value"] = nullptr;
        entry["reason"] = m->reason;
      }
      metrics[name] = entry;
    }
    runs.push_back({
        {"run", ev.run_dir},
        {"data", ev.data_dir},
        {"checkpoint", ev.checkpoint},
        {"backend", ev.backend},
        {"units", {{"data", ev.units}, {"paper_units", ev.paper_units}}},
        {"samples", ev.samples},
        {"et_samples", ev.et_samples},
        {"seed", ev.seed},
        {"counts",
         {{"train", ev.train_shapes}, {"test", ev.test_shapes}, {"vertices", ev.vertices}}},
        {"metrics", metrics},
        {"optimize_lr_latent_units", ev.optimize_lr},
        {"seconds",
         {{"load", ev.load_seconds},
          {"sample", ev.sample_seconds},
          {"e_r", ev.e_r.seconds},
          {"e_r_opt", ev.e_r_opt.seconds},
          {"d_W", ev.d_w.seconds},
          {"d_W_cost_matrix", ev.cost_matrix_seconds},
          {"d_W_ot", ev.ot_seconds},
          {"d_n", ev.d_n.seconds},
          {"e_t", ev.e_t.seconds},
          {"e_t_per_fit", ev.seconds_per_fit},
          {"r_deform", ev.r_deform_seconds},
          {"total", ev.seconds}}},
        {"per_shape",
         {{"d_n_data_units", ev.d_n_per_shape},
          {"e_t_data_units", ev.e_t_per_shape},
          {"r_deform_data_units", ev.r_deform},
          {"fit_iterations", ev.fit_iterations}}},
    });
  }
  const json root = {
      {"tool", "arapd-eval"},
      {"format_version", 1},
      {"options",
       {{"samples", options.samples},
        {"et_samples", options.et_samples},
        {"seed", options.seed},
        {"checkpoint", options.checkpoint},
        {"gpu_backend", options.gpu_backend},
        {"sampler_steps", options.sampler_steps},
        {"optimize_iterations", options.optimize_iterations},
        {"optimize_lr_relative", options.optimize_lr},
        {"fit",
         {{"max_iterations", options.fit.max_iterations},
          {"lambda", options.fit.lambda},
          {"balance_rounds", options.fit.balance_rounds},
          {"tolerance", options.fit.tolerance}}},
        {"threads", options.threads}}},
      {"runs", runs},
  };
  return root.dump(2) + "\n";
}

}  // namespace arapd::learn
