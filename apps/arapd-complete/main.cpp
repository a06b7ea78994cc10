// arapd-complete: complete partial scans with a run's conditional model (paper section
// "Conditional Generation", Fig. 5; DESIGN.md section 6). A thin layer over
// arapd::learn::ConditionalModel and learn/evaluation/completion_eval.h. Outputs go to a
// temporary sibling folder renamed to --out at the end, so a failure leaves no partial output.
// Exit codes: 0 success, 2 bad input or usage, 1 other failures.
#include <filesystem>
#include <iostream>
#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "apps/backend_option.h"
#include "apps/exit_codes.h"
#include "apps/number_checks.h"
#include "apps/staged_folder.h"

#include "geometry/collection/shape_collection.h"
#include "geometry/core/error.h"
#include "geometry/core/file_util.h"
#include "geometry/io/npy.h"
#include "geometry/io/read_mesh.h"
#include "geometry/io/read_point_set.h"
#include "geometry/io/write_mesh.h"
#include "geometry/io/write_point_set.h"
#include "learn/conditional/conditional_model.h"
#include "learn/evaluation/completion_eval.h"

namespace {
namespace fs = std::filesystem;
using arapd::geometry::InputError;
using arapd::geometry::MatrixX3d;

struct Args {
  std::string run, points, out, data;
  int n = 8;
  std::uint64_t seed = 0;
  int sampler_steps = 0;
  bool reconstruct_test = false;
  std::int64_t shapes = 0;
  int views = 1;
  bool overwrite = false;
  arapd::gpu::BackendKind gpu_backend = arapd::gpu::BackendKind::kCpu;
};

std::string extension(const std::string& path) {
  std::string e = fs::path(path).extension().string();
  for (char& c : e) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return e;
}

// A scan's points from .ply / .xyz (points, faces ignored), .obj (its vertices) or .npy ((P, 3)
// float32 or float64).
MatrixX3d read_scan(const std::string& path) {
  if (!fs::is_regular_file(path)) throw InputError("--points '" + path + "': no such file");
  const std::string e = extension(path);
  if (e == ".ply" || e == ".xyz") return arapd::geometry::read_point_set(path).P;
  if (e == ".obj") return arapd::geometry::read_mesh(path).V;
  if (e == ".npy") {
    const arapd::geometry::NpyArray a = arapd::geometry::read_npy(path);
    if (a.shape.size() != 2 || a.shape[1] != 3)
      throw InputError("--points '" + path + "': expected an array of shape (P, 3)");
    const std::vector<double> v = a.to_double();
    MatrixX3d P(a.shape[0], 3);
    for (std::int64_t i = 0; i < a.shape[0]; ++i)
      for (int c = 0; c < 3; ++c) P(i, c) = v[static_cast<std::size_t>(3 * i + c)];
    return P;
  }
  throw InputError("--points '" + path + "': unknown format '" + e +
                   "'; expected .ply, .obj, .xyz or .npy");
}

std::string numbered(const std::string& stem, std::size_t i) {
  char name[64];
  std::snprintf(name, sizeof name, "%s_%03zu.ply", stem.c_str(), i);
  return name;
}

// The completions of one scan into `dir`: completion_000.ply, completion_001.ply, ..., scan.ply and
// scan_distance.npy
// ((P, n) float32: the distance of every scan point to every completion's surface).
nlohmann::json write_scan(const fs::path& dir, const arapd::learn::ScanCompletion& c,
                          const arapd::geometry::TriMesh& tmpl, const MatrixX3d* truth) {
  fs::create_directories(dir);
  for (std::size_t k = 0; k < c.completions.size(); ++k)
    arapd::geometry::write_mesh((dir / numbered("completion", k)).string(),
                                {c.completions[k], tmpl.F});
  arapd::geometry::PointSet scan;
  scan.P = c.scan;
  arapd::geometry::write_point_set((dir / "scan.ply").string(), scan);
  if (truth) arapd::geometry::write_mesh((dir / "ground_truth.ply").string(), {*truth, tmpl.F});
  const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> d =
      c.scan_point_distance.cast<float>();
  arapd::geometry::write_npy(
      (dir / "scan_distance.npy").string(),
      arapd::geometry::make_npy_array<float>({d.rows(), d.cols()}, d.data()));
  nlohmann::json per = nlohmann::json::array();
  for (std::size_t k = 0; k < c.completions.size(); ++k) {
    nlohmann::json one = {{"file", numbered("completion", k)},
                          {"mean_scan_distance", c.scan_distance[k]},
                          {"max_scan_distance", c.scan_point_distance.col(k).maxCoeff()}};
    if (!c.vertex_error.empty()) one["mean_vertex_error"] = c.vertex_error[k];
    per.push_back(one);
  }
  return {{"scan_points", c.scan.rows()}, {"diversity", c.diversity}, {"completions", per}};
}

int run(const Args& args) {
  arapd::apps::check_output_folder(args.out, args.overwrite);
  if (args.reconstruct_test == !args.points.empty())
    throw InputError("give either --points SCAN or --reconstruct-test");
  arapd::learn::ConditionalModel::check_run(args.run);
  MatrixX3d scan;
  if (!args.points.empty()) scan = read_scan(args.points);
  arapd::learn::ConditionalModel model =
      arapd::learn::ConditionalModel::load(args.run, args.gpu_backend);
  std::cout << "conditional model: " << model.checkpoint_path() << "\n";
  std::vector<std::string> warnings;
  if (!args.points.empty()) {
    warnings = model.check_scan(scan, "--points '" + args.points + "'");
    for (const std::string& w : warnings) std::cerr << "arapd-complete: warning: " << w << "\n";
  }

  arapd::apps::StagedFolder staged(args.out, "arapd-complete");
  const fs::path& temporary = staged.path();
  const arapd::geometry::TriMesh& tmpl = model.base().template_mesh();
  nlohmann::json summary = {{"run", args.run},      {"checkpoint", model.checkpoint_path()},
                            {"n", args.n},          {"seed", args.seed},
                            {"warnings", warnings}, {"distance_units", "the collection's"}};
  {
    if (!args.points.empty()) {
      const arapd::learn::ScanCompletion c = arapd::learn::complete_scan(
          model, scan, nullptr, args.n, args.seed, args.sampler_steps, /*keep_shapes=*/true);
      summary["mode"] = "scan";
      summary["points"] = args.points;
      summary["scan"] = write_scan(temporary, c, tmpl, nullptr);
      double mean_distance = 0.0;
      for (double d : c.scan_distance) mean_distance += d / static_cast<double>(args.n);
      std::cout << "wrote " << args.n << " completions of " << scan.rows()
                << " scan points: mean scan-to-completion distance " << mean_distance
                << " (the data's units)";
    } else {
      const std::string data_dir = !args.data.empty() ? args.data : model.base().data_dir();
      const arapd::geometry::ShapeCollection data =
          arapd::geometry::read_shape_collection(data_dir);
      arapd::learn::CompletionEvalOptions o;
      o.n = args.n;
      o.shapes = args.shapes;
      o.views = args.views;
      o.seed = args.seed;
      o.sampler_steps = args.sampler_steps;
      o.keep_shapes = true;
      const arapd::learn::CompletionEval ev =
          arapd::learn::evaluate_completions(model, args.run, data, o);
      nlohmann::json scans = nlohmann::json::array();
      for (const arapd::learn::ScanCompletion& c : ev.scans) {
        char name[64];
        std::snprintf(name, sizeof name, "test_%05lld_view%d", static_cast<long long>(c.shape),
                      c.view);
        const MatrixX3d truth = data.shapes.shape(c.shape).cast<double>();
        nlohmann::json one = write_scan(temporary / name, c, tmpl, &truth);
        one["folder"] = name;
        one["shape"] = c.shape;
        one["view"] = c.view;
        scans.push_back(one);
      }
      summary["mode"] = "reconstruct-test";
      summary["data"] = data_dir;
      summary["metrics"] = nlohmann::json::parse(arapd::learn::completion_json({ev}, o))["runs"][0];
      summary["metrics"].erase("per_scan");
      summary["scans"] = scans;
      std::cout << arapd::learn::format_completion_table({ev});
      std::cout << "wrote " << ev.scans.size() << " completed test view(s)";
    }
    arapd::geometry::write_file_atomically((temporary / "summary.json").string(),
                                           summary.dump(2) + "\n");
    staged.commit();
  }
  std::cout << " to " << args.out << "\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "arapd-complete: complete partial scans with a run's conditional model (train one with "
      "arapd-train --stage conditional --run RUN)."};
  app.footer(
      "--points SCAN (.ply, .obj, .xyz or .npy; in the collection's units and frame): --n "
      "completions as completion_000.ply, completion_001.ply, ..., scan.ply, scan_distance.npy "
      "((points, n): each scan "
      "point's distance to each completion's surface) and summary.json. --reconstruct-test: the "
      "same for held-out views of the run's test shapes (one folder each, with "
      "ground_truth.ply), and the completion errors of docs/evaluation.md \"Completion\".\nExit "
      "codes: 0 success, 2 bad input or usage, 1 other failures.");
  Args args;
  app.add_option("--run", args.run, "run folder with a conditional model")->required();
  app.add_option("--points", args.points, "the partial scan to complete");
  app.add_flag("--reconstruct-test", args.reconstruct_test,
               "complete held-out partial views of the run's test shapes");
  app.add_option("--out", args.out, "output folder")->required();
  app.add_option("--n", args.n, "completions per scan")
      ->check(arapd::apps::kPositive)
      ->capture_default_str();
  app.add_option("--seed", args.seed, "sampler seed")->capture_default_str();
  app.add_option("--sampler-steps", args.sampler_steps,
                 "Heun steps of the EDM sampler (0: the run's config)")
      ->check(arapd::apps::kNonNegative)
      ->capture_default_str();
  app.add_option("--shapes", args.shapes, "--reconstruct-test: the first K test shapes (0: all)")
      ->check(arapd::apps::kNonNegative)
      ->capture_default_str();
  app.add_option("--views", args.views, "--reconstruct-test: held-out views per test shape")
      ->check(arapd::apps::kPositive)
      ->capture_default_str();
  app.add_option("--data", args.data, "--reconstruct-test: dataset (default: the run's)");
  arapd::apps::add_backend_option(app, args.gpu_backend, "cpu | vulkan | cuda | auto");
  app.add_flag("--overwrite", args.overwrite, "replace an existing non-empty --out");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }
  return arapd::apps::run_with_exit_codes("arapd-complete: ", [&] { return run(args); });
}
