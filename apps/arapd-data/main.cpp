// arapd-data: make the built-in shape families, import user collections, make point-cloud
// variants, summarize, validate and export dataset folders (DESIGN.md sections 4, 6 and 7).
// A thin layer over arapd::geometry: parsing and reporting here, every algorithm in the library.
// Exit codes: 0 success, 2 bad input or usage (the message names the file or option and what
// was expected), 1 any other failure. Outputs are written atomically by the library, so a failed
// run leaves no output folder behind.
#include <omp.h>

#include <algorithm>
#include <iostream>
#include <string>
#include <thread>

#include <CLI/CLI.hpp>

#include "apps/exit_codes.h"
#include "apps/number_checks.h"

#include "commands.h"
#include "geometry/core/error.h"

namespace {

constexpr char kFooter[] =
    "A dataset folder holds manifest.json, template.ply + vertices.npy (meshes) or points.npy "
    "[+ normals.npy] (point clouds), params.npy (when a parametric model made the shapes) and "
    "split.json; see docs/data.md.\nExit codes: 0 success, 2 bad input or usage, 1 other "
    "failures. A failed run leaves no output folder.";

}  // namespace

int main(int argc, char** argv) {
  namespace d = arapd::data;
  CLI::App app{"arapd-data: make, import, inspect and export shape collections (dataset folders)."};
  app.footer(kFooter);
  app.require_subcommand(1);

  d::MakeArgs make;
  CLI::App* make_cmd = app.add_subcommand(
      "make",
      "draw a built-in family: 'human' (a body on the skeleton of a BVH motion-capture clip, "
      "posed by its frames) or 'animal' (a procedural quadruped posed by gait cycles), each "
      "shape with its pose and shape parameters, and the body model stored with the folder");
  make_cmd->add_option("family", make.family, "human or animal")
      ->required()
      ->check(CLI::IsMember({"human", "animal"}));
  make_cmd->add_option("--count", make.count, "number of shapes")
      ->check(arapd::apps::kPositive)
      ->capture_default_str();
  make_cmd->add_option("--vertices", make.vertices, "template vertex count (6890: SMPL scale)")
      ->check(arapd::apps::kPositive)
      ->capture_default_str();
  make_cmd->add_option("--seed", make.seed, "seed of every random choice")->capture_default_str();
  make_cmd->add_option("--out", make.out, "dataset folder to write")->required();
  make_cmd
      ->add_option("--poses", make.poses,
                   "motion: the clip's frames (human) or walk/trot/gallop cycles (animal); "
                   "random: bounded random joint angles")
      ->check(CLI::IsMember({"motion", "random"}))
      ->capture_default_str();
  make_cmd->add_option("--bvh", make.bvh,
                       "human only: BVH clip giving the skeleton and the frames (default: CMU "
                       "01_01.bvh from assimp-testmodels)");
  make_cmd->add_option("--height", make.height, "standing height of the template, metres")
      ->check(arapd::apps::kPositive)
      ->capture_default_str();
  make_cmd
      ->add_option("--shape-sigma", make.shape_sigma,
                   "std-dev of the shape parameters (clipped at 3 sigma)")
      ->check(arapd::apps::kNonNegative)
      ->capture_default_str();
  make_cmd->add_option("--test-fraction", make.test_fraction, "share of test shapes, [0, 1)")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  make_cmd->add_flag("--overwrite", make.overwrite, "replace an existing non-empty --out");

  d::ImportArgs import;
  double normalize_height = 0;
  CLI::App* import_cmd = app.add_subcommand(
      "import",
      "import a collection: a folder of OBJ/PLY/OFF meshes with identical connectivity, an "
      "(S, n, 3) .npy stack plus a template mesh, a vertex-animated .md2 model (one shape per "
      "frame) or a folder of PLY/XYZ point clouds");
  import_cmd->add_option("--in", import.in, "source folder or file")->required();
  import_cmd->add_option("--out", import.out, "dataset folder to write")->required();
  import_cmd
      ->add_option("--format", import.format,
                   "auto: a .npy file -> npy, a .md2 file -> md2, a folder with .obj/.off "
                   "files -> obj-folder, with .xyz files -> points, with only .ply files -> "
                   "obj-folder when the first PLY (by name) has faces, else points")
      ->check(CLI::IsMember({"auto", "obj-folder", "npy", "md2", "points"}))
      ->capture_default_str();
  import_cmd->add_option("--template", import.template_mesh,
                         "npy: mesh (.obj/.ply/.off) giving connectivity and rest shape");
  CLI::Option* normalize_opt = import_cmd->add_option(
      "--normalize-height", normalize_height,
      "scale so the mean height along --up-axis is this (units become m); default: keep the "
      "source units");
  normalize_opt->check(arapd::apps::kPositive);
  import_cmd->add_option("--up-axis", import.up_axis, "axis of the height: x, y or z")
      ->check(CLI::IsMember({"x", "y", "z"}))
      ->capture_default_str();
  import_cmd->add_option("--name", import.name, "collection name (default: the source's stem)");
  import_cmd->add_option("--units", import.units, "units of the source coordinates, recorded")
      ->capture_default_str();
  import_cmd->add_option("--test-fraction", import.test_fraction, "share of test shapes, [0, 1)")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  import_cmd->add_option("--seed", import.seed, "seed of the split (and of point subsets)")
      ->capture_default_str();
  import_cmd
      ->add_option("--weld-tolerance", import.weld_tolerance,
                   "md2: weld corners equal to this cell size in every frame (0: exactly equal)")
      ->check(arapd::apps::kNonNegative)
      ->capture_default_str();
  import_cmd
      ->add_option("--points", import.points,
                   "points: keep a seeded subset of this many points per cloud (0: every cloud "
                   "must have the same count)")
      ->check(arapd::apps::kNonNegative)
      ->capture_default_str();
  import_cmd->add_flag("--overwrite", import.overwrite, "replace an existing non-empty --out");

  d::PointsArgs points;
  CLI::App* points_cmd = app.add_subcommand(
      "points",
      "make the point-cloud variant of a mesh dataset: independent area-uniform samples per "
      "shape with normals (no correspondences), optional noise and partial views; params and "
      "split are kept");
  points_cmd->add_option("--in", points.in, "mesh dataset folder")->required();
  points_cmd->add_option("--out", points.out, "points dataset folder to write")->required();
  points_cmd->add_option("--points", points.points, "samples per shape")
      ->check(arapd::apps::kPositive)
      ->capture_default_str();
  points_cmd
      ->add_option("--noise", points.noise,
                   "std-dev of Gaussian noise per axis, in the data's units")
      ->check(arapd::apps::kNonNegative)
      ->capture_default_str();
  points_cmd->add_flag("--partial", points.partial,
                       "keep only the side visible from a random viewpoint per shape");
  points_cmd
      ->add_option("--views", points.views,
                   "with --partial: views per shape, each from its own viewpoint (cloud k * "
                   "views + j is view j of shape k; view_directions.npy records each viewpoint)")
      ->check(arapd::apps::kPositive)
      ->capture_default_str();
  points_cmd->add_option("--seed", points.seed, "sampling seed")->capture_default_str();
  points_cmd->add_flag("--overwrite", points.overwrite, "replace an existing non-empty --out");

  std::string info_dir;
  CLI::App* info_cmd = app.add_subcommand(
      "info",
      "summarize a dataset folder: name, kind, family, units, counts, parameter names, split "
      "sizes, bounding box, whether a body model is stored");
  info_cmd->add_option("dir", info_dir, "dataset folder")->required();

  std::string validate_dir;
  CLI::App* validate_cmd = app.add_subcommand(
      "validate",
      "check a dataset folder: every file and field, the template mesh (validate_mesh), finite "
      "coordinates in every shape and the stored body model; prints OK or the problems (exit 2)");
  validate_cmd->add_option("dir", validate_dir, "dataset folder")->required();

  d::ExportArgs exp;
  CLI::App* export_cmd = app.add_subcommand(
      "export",
      "write shapes as one file each (shape_00000.ply, ...) to look at them in any viewer: "
      "meshes as PLY or OBJ, point clouds as PLY or XYZ point sets (with normals)");
  export_cmd->add_option("dir", exp.dir, "dataset folder")->required();
  export_cmd->add_option("--format", exp.format, "ply or obj (meshes), ply or xyz (point clouds)")
      ->check(CLI::IsMember({"ply", "obj", "xyz"}))
      ->capture_default_str();
  export_cmd->add_option("--out", exp.out, "folder to write (written whole or not at all)")
      ->required();
  export_cmd
      ->add_option("--shapes", exp.shapes,
                   "all, or comma-separated shape indices and ranges (0,3,5-9)")
      ->capture_default_str();
  export_cmd->add_option("--split", exp.split, "only shapes of this split: train, test or all")
      ->check(CLI::IsMember({"train", "test", "all"}))
      ->capture_default_str();
  export_cmd->add_flag("--binary", exp.binary, "binary PLY (meshes)");
  export_cmd->add_flag("--overwrite", exp.overwrite, "replace an existing non-empty --out");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }
  omp_set_num_threads(static_cast<int>(std::max(1u, std::thread::hardware_concurrency())));

  CLI::App* chosen = app.get_subcommands().front();
  const std::string prefix = "arapd-data " + chosen->get_name() + ": ";
  return arapd::apps::run_with_exit_codes(prefix, [&] {
    if (chosen == make_cmd) return d::run_make(make);
    if (chosen == import_cmd) {
      if (normalize_opt->count() > 0) import.normalize_height = normalize_height;
      return d::run_import(import);
    }
    if (chosen == points_cmd) return d::run_points(points);
    if (chosen == info_cmd) return d::run_info(info_dir);
    if (chosen == validate_cmd) return d::run_validate(validate_dir);
    if (chosen == export_cmd) return d::run_export(exp);
    return 1;
  });
}
