#include "learn/evaluation/completion_eval.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <iomanip>
#include <sstream>

#include <nlohmann/json.hpp>

#include "geometry/core/error.h"
#include "geometry/mesh/closest_point.h"

namespace arapd::learn {
namespace {

double mean_distance(const geometry::MatrixX3d& a, const geometry::MatrixX3d& b) {
  return (a - b).rowwise().norm().mean();
}

double mean(const std::vector<double>& v) {
  double s = 0.0;
  for (double x : v) s += x;
  return v.empty() ? 0.0 : s / static_cast<double>(v.size());
}

}  // namespace

ScanCompletion complete_scan(ConditionalModel& model, const geometry::MatrixX3d& scan,
                             const geometry::MatrixX3d* truth, int n, std::uint64_t seed,
                             int sampler_steps, bool keep_shapes) {
  ScanCompletion out;
  const Eigen::MatrixXd codes = model.complete_codes(scan, n, seed, sampler_steps);
  std::vector<geometry::MatrixX3d> shapes = model.base().decode(codes);
  geometry::TriMesh mesh;
  mesh.F = model.base().template_mesh().F;
  if (keep_shapes) out.scan_point_distance.resize(scan.rows(), n);
  for (int k = 0; k < n; ++k) {
    const geometry::MatrixX3d& V = shapes[static_cast<std::size_t>(k)];
    if (truth) out.vertex_error.push_back(mean_distance(V, *truth));
    mesh.V = V;
    const std::vector<geometry::ClosestPoint> closest =
        geometry::closest_points_on_mesh(mesh, scan);
    double sum = 0.0;
    for (std::size_t i = 0; i < closest.size(); ++i) {
      sum += closest[i].distance;
      if (keep_shapes)
        out.scan_point_distance(static_cast<Eigen::Index>(i), k) = closest[i].distance;
    }
    out.scan_distance.push_back(sum / static_cast<double>(closest.size()));
  }
  double pairs = 0.0, total = 0.0;
  for (int a = 0; a < n; ++a)
    for (int b = a + 1; b < n; ++b, pairs += 1.0)
      total +=
          mean_distance(shapes[static_cast<std::size_t>(a)], shapes[static_cast<std::size_t>(b)]);
  out.diversity = pairs > 0 ? total / pairs : 0.0;
  if (keep_shapes) {
    out.scan = scan;
    out.completions = std::move(shapes);
  }
  return out;
}

CompletionEval evaluate_completions(ConditionalModel& model, const std::string& run_dir,
                                    const geometry::ShapeCollection& data,
                                    const CompletionEvalOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  if (options.n < 1 || options.views < 1 || options.shapes < 0)
    throw geometry::InputError("completion evaluation: n and views must be >= 1, shapes >= 0");
  const std::vector<std::int64_t>& test = data.split.test;
  if (test.empty())
    throw geometry::InputError("data '" + data.manifest.name +
                               "': split.json has no test shapes to complete");
  if (data.shapes.num_points != model.base().num_vertices())
    throw geometry::InputError(
        "data '" + data.manifest.name + "': shapes of " + std::to_string(data.shapes.num_points) +
        " vertices, the run's template has " + std::to_string(model.base().num_vertices()));
  const std::int64_t count =
      options.shapes > 0 ? std::min<std::int64_t>(options.shapes, test.size()) : test.size();
  CompletionEval ev;
  ev.run_dir = run_dir;
  ev.checkpoint = model.checkpoint_path();
  ev.units = data.manifest.units;
  ev.paper_units = data.manifest.units == "m";
  ev.n = options.n;
  std::vector<double> means, bests, diversities, scan_distances, prior_means, prior_bests,
      reconstructions;
  for (std::int64_t t = 0; t < count; ++t) {
    const std::int64_t s = test[static_cast<std::size_t>(t)];
    const geometry::MatrixX3d truth = data.shapes.shape(s).cast<double>();
    // The references: n unconditional samples (seeds apart from the completions') and the
    // reconstruction of the whole shape.
    std::vector<double> prior;
    for (const geometry::MatrixX3d& V : model.base().decode(model.base().sample_codes(
             options.n, options.seed + 0x9e3779b9ULL + static_cast<std::uint64_t>(t),
             options.sampler_steps)))
      prior.push_back(mean_distance(V, truth));
    const double reconstruction = model.base().reconstruct(truth).vertex_error.mean();
    prior_means.push_back(mean(prior));
    prior_bests.push_back(*std::min_element(prior.begin(), prior.end()));
    reconstructions.push_back(reconstruction);
    for (int v = 0; v < options.views; ++v) {
      const PartialView view = model.test_view(truth, s, v);
      ScanCompletion c =
          complete_scan(model, view.points, &truth, options.n,
                        options.seed + static_cast<std::uint64_t>(t * options.views + v),
                        options.sampler_steps, options.keep_shapes);
      c.shape = s;
      c.view = v;
      c.direction = view.direction;
      c.unconditional_error = prior;
      c.reconstruction_error = reconstruction;
      means.push_back(mean(c.vertex_error));
      bests.push_back(*std::min_element(c.vertex_error.begin(), c.vertex_error.end()));
      diversities.push_back(c.diversity);
      scan_distances.push_back(mean(c.scan_distance));
      ev.scans.push_back(std::move(c));
    }
  }
  ev.mean_of_n = mean(means);
  ev.best_of_n = mean(bests);
  ev.diversity = mean(diversities);
  ev.scan_distance = mean(scan_distances);
  ev.unconditional_mean_of_n = mean(prior_means);
  ev.unconditional_best_of_n = mean(prior_bests);
  ev.reconstruction = mean(reconstructions);
  ev.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return ev;
}

std::string format_completion_table(const std::vector<CompletionEval>& evaluations) {
  std::ostringstream out;
  for (const CompletionEval& ev : evaluations) {
    const double f = ev.paper_units ? 1000.0 : 1.0;
    const std::string unit = ev.paper_units ? " mm" : " " + ev.units;
    auto value = [&](double v) {
      char text[32];
      std::snprintf(text, sizeof text, "%.2f", f * v);
      return text + unit;
    };
    out << ev.run_dir << ": " << ev.scans.size() << (ev.scans.size() == 1 ? " scan" : " scans")
        << " x " << ev.n << (ev.n == 1 ? " completion" : " completions") << ": error mean-of-n "
        << value(ev.mean_of_n) << ", best-of-n " << value(ev.best_of_n) << ", diversity "
        << value(ev.diversity) << ", scan-to-completion " << value(ev.scan_distance)
        << "; unconditional samples: mean-of-n " << value(ev.unconditional_mean_of_n)
        << ", best-of-n " << value(ev.unconditional_best_of_n) << "; reconstruction "
        << value(ev.reconstruction) << " (" << std::fixed << std::setprecision(1) << ev.seconds
        << " s)\n";
    out.unsetf(std::ios::floatfield);
  }
  return out.str();
}

std::string completion_json(const std::vector<CompletionEval>& evaluations,
                            const CompletionEvalOptions& options) {
  nlohmann::json runs = nlohmann::json::array();
  for (const CompletionEval& ev : evaluations) {
    nlohmann::json scans = nlohmann::json::array();
    for (const ScanCompletion& c : ev.scans)
      scans.push_back({{"shape", c.shape},
                       {"view", c.view},
                       {"direction", {c.direction.x(), c.direction.y(), c.direction.z()}},
                       {"vertex_error", c.vertex_error},
                       {"scan_distance", c.scan_distance},
                       {"diversity", c.diversity},
                       {"unconditional_error", c.unconditional_error},
                       {"reconstruction_error", c.reconstruction_error}});
    runs.push_back({{"run", ev.run_dir},
                    {"checkpoint", ev.checkpoint},
                    {"units", ev.units},
                    {"n", ev.n},
                    {"scans", ev.scans.size()},
                    {"mean_of_n", ev.mean_of_n},
                    {"best_of_n", ev.best_of_n},
                    {"diversity", ev.diversity},
                    {"scan_to_completion", ev.scan_distance},
                    {"unconditional_mean_of_n", ev.unconditional_mean_of_n},
                    {"unconditional_best_of_n", ev.unconditional_best_of_n},
                    {"reconstruction", ev.reconstruction},
                    {"seconds", ev.seconds},
                    {"per_scan", scans}});
  }
  const nlohmann::json out = {{"metric_units", "data units (the manifest's units)"},
                              {"n", options.n},
                              {"views", options.views},
                              {"shapes", options.shapes},
                              {"seed", options.seed},
                              {"runs", runs}};
  return out.dump(2) + "\n";
}

}  // namespace arapd::learn
