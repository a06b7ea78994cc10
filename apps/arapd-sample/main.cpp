// arapd-sample: use a trained run (DESIGN.md section 6): random shapes (EDM sampling, then
// decoding), interpolation between two shapes in latent space, and reconstruction of a shape
// with its per-vertex error; on an implicit run the same modes give meshed surfaces. A thin layer
// over arapd::learn::TrainedModel. Outputs go to a temporary sibling folder renamed to --out at the
// end, so a failure leaves no partial output. Exit codes: 0 success, 2 bad input or usage, 1 other
// failures.
#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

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
#include "geometry/kernels/chamfer_hausdorff.h"
#include "geometry/mesh/sample_surface.h"
#include "gpu/make_backend.h"
#include "learn/stages/model.h"

namespace {
namespace fs = std::filesystem;
using arapd::geometry::InputError;
using arapd::geometry::MatrixX3d;

struct Args {
  std::string run, out, data, format = "ply";
  arapd::gpu::BackendKind gpu_backend = arapd::gpu::BackendKind::kCpu;
  std::int64_t n = 8;
  std::uint64_t seed = 0;
  int sampler_steps = 0;
  std::vector<std::string> interpolate;
  int steps = 5;
  std::string reconstruct;
  bool overwrite = false;
  bool report = false;  // --report: run arapd-report on the output folder (write_report)
};

bool is_index(const std::string& text) {
  return !text.empty() && std::all_of(text.begin(), text.end(),
                                      [](unsigned char c) { return std::isdigit(c) != 0; });
}

// "-1", "+3": meant as an index, not a file name.
bool is_signed_index(const std::string& text) {
  return text.size() > 1 && (text[0] == '-' || text[0] == '+') && is_index(text.substr(1));
}

// A shape by index into the run's dataset (or --data), or a mesh file with the template's
// vertex count.
MatrixX3d load_shape(const std::string& which, const Args& args, arapd::learn::TrainedModel& model,
                     const arapd::geometry::ShapeCollection* data) {
  if (is_signed_index(which))
    throw InputError("shape index " + which +
                     ": expected an index 0, 1, ... into the dataset or a "
                     "mesh file");
  if (is_index(which)) {
    if (!data)
      throw InputError("shape " + which +
                       ": an index needs the dataset (--data, or the run's "
                       "recorded data folder)");
    const std::int64_t i = std::stoll(which);
    if (i >= data->shapes.num_shapes)
      throw InputError("shape index " + which + " is out of range: the dataset has " +
                       std::to_string(data->shapes.num_shapes) + " shapes");
    return data->shapes.shape(i).cast<double>();
  }
  const arapd::geometry::TriMesh mesh = arapd::geometry::read_mesh(which);
  if (mesh.V.rows() != model.num_vertices())
    throw InputError("'" + which + "': " + std::to_string(mesh.V.rows()) +
                     " vertices, the run's template has " + std::to_string(model.num_vertices()) +
                     " (shapes must be registered to the template)");
  return mesh.V;
}

std::string numbered(const std::string& stem, std::size_t i, const std::string& format) {
  std::ostringstream name;
  name << stem << "_" << std::setw(3) << std::setfill('0') << i << "." << format;
  return name.str();
}

void write_shapes(const fs::path& dir, const std::string& stem,
                  const std::vector<MatrixX3d>& shapes, const arapd::geometry::TriMesh& tmpl,
                  const std::string& format) {
  for (std::size_t i = 0; i < shapes.size(); ++i)
    arapd::geometry::write_mesh((dir / numbered(stem, i, format)).string(), {shapes[i], tmpl.F},
                                {format == "ply"});
}

// The sampled codes (count by d) as DIR/codes.npy, float32.
void write_codes(const fs::path& dir, const Eigen::MatrixXd& codes) {
  const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> rows =
      codes.cast<float>();
  arapd::geometry::write_npy(
      (dir / "codes.npy").string(),
      arapd::geometry::make_npy_array<float>({rows.rows(), rows.cols()}, rows.data()));
}

// Implicit runs (issue 18): a shape is a point cloud, by index into the run's points dataset
// (or --data) or a .ply point file in the collection's units and frame.
MatrixX3d load_cloud(const std::string& which, const arapd::geometry::ShapeCollection* data) {
  if (is_signed_index(which))
    throw InputError("shape index " + which +
                     ": expected an index 0, 1, ... into the dataset or a point file");
  if (is_index(which)) {
    if (!data)
      throw InputError("shape " + which +
                       ": an index needs the dataset (--data, or the run's recorded data folder)");
    const std::int64_t i = std::stoll(which);
    if (i >= data->shapes.num_shapes)
      throw InputError("shape index " + which + " is out of range: the dataset has " +
                       std::to_string(data->shapes.num_shapes) + " shapes");
    return data->shapes.shape(i).cast<double>();
  }
  return arapd::geometry::read_point_set(which).P;
}

// The surfaces of an implicit run, one mesh file each, and their topology for summary.json.
nlohmann::json write_surfaces(const fs::path& dir, const std::string& stem,
                              const std::vector<arapd::learn::TrainedModel::Surface>& surfaces,
                              const std::string& format) {
  nlohmann::json rows = nlohmann::json::array();
  for (std::size_t i = 0; i < surfaces.size(); ++i) {
    const auto& s = surfaces[i];
    const std::string name = numbered(stem, i, format);
    // An empty surface (g never crosses zero in the box) is reported, not written.
    if (s.mesh.F.rows() > 0)
      arapd::geometry::write_mesh((dir / name).string(), s.mesh, {format == "ply"});
    rows.push_back({{"file", s.mesh.F.rows() > 0 ? nlohmann::json(name) : nlohmann::json()},
                    {"vertices", s.mesh.V.rows()},
                    {"faces", s.mesh.F.rows()},
                    {"components", s.components},
                    {"closed", s.closed},
                    {"genus", s.genus},
                    {"dropped_components", s.dropped_components},
                    {"decoder_evaluations", s.evaluations},
                    {"dense_grid_samples", s.dense_samples},
                    {"seconds", s.seconds}});
  }
  return rows;
}

// arapd-sample's modes on an implicit run, writing into `dir` and `summary`.
void run_implicit(const Args& args, arapd::learn::TrainedModel& model,
                  const arapd::geometry::ShapeCollection* data, const fs::path& dir,
                  nlohmann::json& summary) {
  const std::unique_ptr<arapd::gpu::Backend> backend = arapd::gpu::make_backend(args.gpu_backend);
  auto genus0 = [](const std::vector<arapd::learn::TrainedModel::Surface>& surfaces) {
    return std::count_if(surfaces.begin(), surfaces.end(),
                         [](const auto& s) { return s.is_sphere_like(); });
  };
  if (!args.interpolate.empty()) {
    const Eigen::MatrixXd ends = model.encode_points(
        {load_cloud(args.interpolate[0], data), load_cloud(args.interpolate[1], data)});
    if (args.steps < 2)
      throw InputError("--steps is " + std::to_string(args.steps) +
                       ", expected at least 2 (both end shapes are included)");
    Eigen::MatrixXd codes(args.steps, ends.cols());
    for (int i = 0; i < args.steps; ++i) {
      const double t = double(i) / (args.steps - 1);
      codes.row(i) = (1.0 - t) * ends.row(0) + t * ends.row(1);
    }
    const auto surfaces = model.decode_surfaces(codes, *backend);
    summary["surfaces"] = write_surfaces(dir, "interpolation", surfaces, args.format);
    summary["mode"] = "interpolate";
    summary["from"] = args.interpolate[0];
    summary["to"] = args.interpolate[1];
    summary["steps"] = args.steps;
    std::cout << "wrote " << args.steps << " interpolated surfaces (" << genus0(surfaces)
              << " one closed genus-0 component)";
  } else if (!args.reconstruct.empty()) {
    const MatrixX3d cloud = load_cloud(args.reconstruct, data);
    const auto surfaces = model.decode_surfaces(model.encode_points({cloud}), *backend);
    const auto& surface = surfaces.front();
    summary["surfaces"] = write_surfaces(dir, "reconstruction", surfaces, args.format);
    arapd::geometry::write_point_set((dir / "input.ply").string(), {cloud, {}});
    summary["mode"] = "reconstruct";
    summary["shape"] = args.reconstruct;
    if (surface.mesh.F.rows() == 0)
      throw InputError("reconstruct: the decoder's surface of '" + args.reconstruct +
                       "' is empty (g does not cross zero in the run's box)");
    // The distance between the input points and the surface, measured against 100,000
    // area-uniform samples of it (so each point-to-surface distance is over-estimated by at
    // most about the samples' spacing): mean both ways (Chamfer) and the Hausdorff distance.
    const arapd::geometry::MatrixX3f samples =
        arapd::geometry::sample_surface(surface.mesh, 100000).P.cast<float>();
    const arapd::geometry::MatrixX3f points = cloud.cast<float>();
    const arapd::geometry::ChamferHausdorff d = arapd::geometry::chamfer_hausdorff(points, samples);
    summary["mean_point_to_surface"] = d.mean_a_to_b;
    summary["mean_surface_to_points"] = d.mean_b_to_a;
    summary["hausdorff"] = d.hausdorff;
    std::cout << "reconstruction: mean distance of the input points to the surface "
              << d.mean_a_to_b << ", of the surface to the points " << d.mean_b_to_a
              << ", Hausdorff " << d.hausdorff << " (the data's units)";
  } else {
    const Eigen::MatrixXd codes = model.sample_codes(args.n, args.seed, args.sampler_steps);
    const auto surfaces = model.decode_surfaces(codes, *backend);
    summary["surfaces"] = write_surfaces(dir, "sample", surfaces, args.format);
    write_codes(dir, codes);
    summary["mode"] = "random";
    summary["count"] = args.n;
    summary["seed"] = args.seed;
    std::cout << "wrote " << args.n << " random surfaces (" << genus0(surfaces)
              << " one closed genus-0 component)";
  }
}

int run(const Args& args) {
  arapd::apps::check_output_folder(args.out, args.overwrite);
  arapd::learn::TrainedModel model = arapd::learn::TrainedModel::load(args.run, args.gpu_backend);
  std::cout << "model: " << model.checkpoint_path();
  if (!model.checkpoint_note().empty()) std::cout << " (" << model.checkpoint_note() << ")";
  std::cout << "\n";
  std::unique_ptr<arapd::geometry::ShapeCollection> data;
  const std::string data_dir = !args.data.empty() ? args.data : model.data_dir();
  const bool needs_data = (args.interpolate.size() == 2 &&
                           (is_index(args.interpolate[0]) || is_index(args.interpolate[1]))) ||
                          is_index(args.reconstruct);
  if (needs_data)
    data = std::make_unique<arapd::geometry::ShapeCollection>(
        arapd::geometry::read_shape_collection(data_dir));

  arapd::apps::StagedFolder staged(args.out, "arapd-sample");
  const fs::path& temporary = staged.path();
  nlohmann::json summary = {{"run", args.run}, {"checkpoint", model.checkpoint_path()}};
  {
    if (model.is_implicit()) {
      run_implicit(args, model, data.get(), temporary, summary);
    } else if (const arapd::geometry::TriMesh& tmpl = model.template_mesh();
               !args.interpolate.empty()) {
      const MatrixX3d a = load_shape(args.interpolate[0], args, model, data.get());
      const MatrixX3d b = load_shape(args.interpolate[1], args, model, data.get());
      write_shapes(temporary, "interpolation", model.interpolate(a, b, args.steps), tmpl,
                   args.format);
      summary["mode"] = "interpolate";
      summary["from"] = args.interpolate[0];
      summary["to"] = args.interpolate[1];
      summary["steps"] = args.steps;
      std::cout << "wrote " << args.steps << " interpolated shapes";
    } else if (!args.reconstruct.empty()) {
      const MatrixX3d shape = load_shape(args.reconstruct, args, model, data.get());
      const auto result = model.reconstruct(shape);
      arapd::geometry::write_mesh((temporary / ("reconstruction." + args.format)).string(),
                                  {result.V, tmpl.F}, {args.format == "ply"});
      arapd::geometry::write_mesh((temporary / ("input." + args.format)).string(), {shape, tmpl.F},
                                  {args.format == "ply"});
      const Eigen::VectorXf error = result.vertex_error.cast<float>();
      arapd::geometry::write_npy(
          (temporary / "vertex_error.npy").string(),
          arapd::geometry::make_npy_array<float>({error.size()}, error.data()));
      summary["mode"] = "reconstruct";
      summary["shape"] = args.reconstruct;
      summary["mean_vertex_error"] = result.vertex_error.mean();
      summary["max_vertex_error"] = result.vertex_error.maxCoeff();
      std::cout << "reconstruction: mean vertex error " << result.vertex_error.mean() << ", max "
                << result.vertex_error.maxCoeff() << " (the data's units)";
    } else {
      const Eigen::MatrixXd codes = model.sample_codes(args.n, args.seed, args.sampler_steps);
      write_shapes(temporary, "sample", model.decode(codes), tmpl, args.format);
      write_codes(temporary, codes);
      summary["mode"] = "random";
      summary["count"] = args.n;
      summary["seed"] = args.seed;
      std::cout << "wrote " << args.n << " random shapes";
    }
    arapd::geometry::write_file_atomically((temporary / "summary.json").string(),
                                           summary.dump(2) + "\n");
    staged.commit();
  }
  std::cout << " to " << args.out << "\n";
  return 0;
}

// --report: arapd-report (the program beside this one) on the folder just written, into
// OUT/report. A separate program, so sampling keeps no dependency on the report's code.
int write_report(const Args& args) {
  auto quote = [](const std::string& text) {
    std::string q = "'";
    for (char c : text) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
    return q + "'";
  };
  std::error_code error;
  const fs::path self = fs::read_symlink("/proc/self/exe", error);
  const std::string program =
      error ? "arapd-report" : (self.parent_path() / "arapd-report").string();
  const std::string command = quote(program) + " --run " + quote(args.run) + " --samples " +
                              quote(args.out) + " --out " +
                              quote((fs::path(args.out) / "report").string()) + " --overwrite";
  std::cout << std::flush;  // our lines before the child's
  const int status = std::system(command.c_str());
  if (status != 0) {
    std::cerr << "arapd-sample: the samples are written; arapd-report failed: " << command << "\n";
    return 1;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "arapd-sample: random shapes, interpolations and reconstructions from a trained run."};
  app.footer(
      "Modes: default random (--n shapes: sample_XXX.ply and codes.npy); --interpolate A B "
      "(interpolation_XXX.ply, --steps shapes from A to B); --reconstruct X (reconstruction.ply, "
      "input.ply, vertex_error.npy). A and B and X are shape indices into the run's dataset or "
      "mesh files registered to its template. On an implicit run (a points dataset) the shapes are "
      "surfaces meshed per code (summary.json: vertices, faces, components, closed, genus), A, B "
      "and X are indices or .ply point files, and --reconstruct reports point-to-surface "
      "distances instead of vertex_error.npy. summary.json says what was done.\nExit codes: 0 "
      "success, 2 bad input or usage, 1 other failures.");
  Args args;
  app.add_option("--run", args.run, "run folder written by arapd-train (Stage I finished)")
      ->required();
  app.add_option("--out", args.out, "output folder")->required();
  app.add_option("--n", args.n, "random mode: number of shapes")
      ->check(arapd::apps::kPositive)
      ->capture_default_str();
  app.add_option("--seed", args.seed, "random mode: sampler seed")->capture_default_str();
  app.add_option("--sampler-steps", args.sampler_steps,
                 "Heun steps of the EDM sampler (0: the run's config)")
      ->check(arapd::apps::kNonNegative)
      ->capture_default_str();
  auto* interpolate = app.add_option("--interpolate", args.interpolate,
                                     "two shapes A B (index or mesh file) to interpolate")
                          ->expected(2);
  app.add_option("--steps", args.steps, "interpolation: shapes from A to B, both included")
      ->check(CLI::Range(2, 100000))
      ->capture_default_str();
  app.add_option("--reconstruct", args.reconstruct, "shape (index or mesh file) to reconstruct")
      ->excludes(interpolate);
  app.add_option("--data", args.data, "dataset for shape indices (default: the run's)");
  app.add_option("--format", args.format, "ply or obj")
      ->check(CLI::IsMember({"ply", "obj"}))
      ->capture_default_str();
  arapd::apps::add_backend_option(app, args.gpu_backend, "cpu | vulkan | cuda | auto");
  app.add_flag("--overwrite", args.overwrite, "replace an existing non-empty --out");
  app.add_flag("--report", args.report,
               "also write an HTML report of the shapes into OUT/report (runs arapd-report)");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }
  const int code = arapd::apps::run_with_exit_codes("arapd-sample: ", [&] { return run(args); });
  return code == 0 && args.report ? write_report(args) : code;
}
