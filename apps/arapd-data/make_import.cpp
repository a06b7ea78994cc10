// The subcommands that write a dataset folder: make (built-in families), import (user
// collections) and points (point-cloud variant of a mesh collection).
#include <chrono>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <string>

#include "commands.h"
#include "geometry/body/body_family.h"
#include "geometry/collection/point_collection.h"
#include "geometry/collection/shape_collection.h"
#include "geometry/core/error.h"
#include "geometry/io/import_md2.h"
#include "geometry/io/import_mesh_folder.h"
#include "geometry/io/import_npy_stack.h"
#include "geometry/io/import_options.h"
#include "geometry/io/import_point_folder.h"
#include "geometry/io/npy.h"

namespace arapd::data {

namespace fs = std::filesystem;
namespace g = arapd::geometry;
using g::InputError;

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void print_written(const std::string& command, const std::string& dir, const g::ShapeCollection& c,
                   double seconds) {
  const bool mesh = c.manifest.kind == g::CollectionKind::kMesh;
  std::cout << "arapd-data " << command << ": wrote " << c.shapes.num_shapes << " shapes ("
            << (mesh ? "mesh" : "points") << ", " << c.shapes.num_points
            << (mesh ? " vertices, " + std::to_string(c.template_mesh.F.rows()) + " faces"
                     : std::string(" points"))
            << (c.normals.empty() ? "" : ", normals") << ", split " << c.split.train.size()
            << " train / " << c.split.test.size() << " test) to " << dir << " in " << std::fixed
            << std::setprecision(2) << seconds << " s\n";
}

}  // namespace

int run_make(const MakeArgs& args) {
  const auto t0 = std::chrono::steady_clock::now();
  check_output_folder("--out", args.out, args.overwrite);
  g::BodyFamilyOptions o;
  o.family = args.family == "human" ? g::FamilyKind::kHuman : g::FamilyKind::kAnimal;
  o.count = args.count;
  o.vertices = args.vertices;
  o.seed = args.seed;
  o.poses = args.poses == "random" ? g::PoseSource::kRandom : g::PoseSource::kMotion;
  if (!args.bvh.empty()) {
    if (o.family != g::FamilyKind::kHuman) {
      throw InputError("--bvh: only the human family is posed by a BVH clip ('" + args.bvh +
                       "' given for animal)");
    }
    o.bvh_path = args.bvh;
  }
  o.height = args.height;
  o.shape_sigma = args.shape_sigma;
  o.test_fraction = args.test_fraction;

  g::BodyModel model;
  const g::ShapeCollection c = g::make_body_family(o, &model);
  ParentFolders parents(args.out);
  g::write_body_family(args.out, c, model, args.overwrite);
  parents.keep();
  print_written("make " + args.family, args.out, c, seconds_since(t0));
  return 0;
}

int run_import(const ImportArgs& args) {
  const auto t0 = std::chrono::steady_clock::now();
  check_output_folder("--out", args.out, args.overwrite, args.in);
  const std::string format = args.format == "auto" ? detect_import_format(args.in) : args.format;
  if (format == "npy" && args.template_mesh.empty()) {
    throw InputError("--template: importing the .npy stack '" + args.in +
                     "' needs a template mesh (.obj, .ply or .off) giving the connectivity");
  }
  if (format != "npy" && !args.template_mesh.empty()) {
    throw InputError("--template: only used with --format npy (the format of '" + args.in +
                     "' is " + format + ")");
  }
  if (format != "points" && args.points != 0) {
    throw InputError("--points: only used with --format points (the format of '" + args.in +
                     "' is " + format + ")");
  }

  g::ImportOptions o;
  o.name = args.name;
  o.units = args.units;
  o.test_fraction = args.test_fraction;
  o.split_seed = args.seed;
  if (args.normalize_height) {
    g::NormalizeHeightOptions n;
    n.target_height = *args.normalize_height;
    n.up_axis = parse_axis("--up-axis", args.up_axis);
    o.normalize = n;
  } else {
    parse_axis("--up-axis", args.up_axis);  // still reject a bad value
  }

  g::ShapeCollection c;
  if (format == "obj-folder") {
    c = g::import_mesh_folder(args.in, o);
  } else if (format == "npy") {
    c = g::import_npy_stack(args.in, args.template_mesh, o);
  } else if (format == "md2") {
    g::ImportMd2Options md2;
    md2.weld_tolerance = args.weld_tolerance;
    c = g::import_md2(args.in, o, md2);
  } else if (format == "points") {
    g::ImportPointFolderOptions p;
    p.num_points = args.points;
    p.seed = args.seed;
    c = g::import_point_folder(args.in, o, p);
  } else {
    throw InputError("--format: '" + format +
                     "' is not a format (expected auto, obj-folder, npy, md2 or points)");
  }
  if (format == "md2" && c.manifest.attributes.count("md2_dropped_faces")) {
    std::cout << "arapd-data import: md2 frames " << c.manifest.attributes["md2_frames"]
              << ", triangles " << c.manifest.attributes["md2_triangles"] << ", welded "
              << c.manifest.attributes["md2_corners"] << " corners into " << c.shapes.num_points
              << " vertices, dropped " << c.manifest.attributes["md2_dropped_faces"] << " faces\n";
  }
  g::WriteShapeCollectionOptions w;
  w.overwrite = args.overwrite;
  ParentFolders parents(args.out);
  g::write_shape_collection(args.out, c, w);
  parents.keep();
  print_written("import (" + format + ")", args.out, c, seconds_since(t0));
  return 0;
}

int run_points(const PointsArgs& args) {
  const auto t0 = std::chrono::steady_clock::now();
  check_output_folder("--out", args.out, args.overwrite, args.in);
  const g::ShapeCollection meshes = g::read_shape_collection(args.in);
  if (meshes.manifest.kind != g::CollectionKind::kMesh) {
    throw InputError("--in: '" + args.in +
                     "' already holds point clouds (manifest.json kind \"points\"); expected a "
                     "mesh collection (kind \"mesh\")");
  }
  g::PointCollectionOptions o;
  o.points = args.points;
  o.noise = args.noise;
  o.partial = args.partial;
  o.seed = args.seed;
  o.views = args.views;
  if (args.views > 1 && !args.partial)
    throw InputError("--views " + std::to_string(args.views) +
                     ": several views per shape are partial views; add --partial");
  g::MatrixX3d directions;
  g::ShapeCollection c = g::make_point_collection(meshes, o, &directions);
  c.manifest.attributes["points_source"] = fs::absolute(args.in).lexically_normal().string();

  // Files beside the standard ones (a body model: skeleton, skinning weights) travel with the
  // point clouds, and so does the template they refer to, so the parametric model stays
  // available (metric e_t). They are copied into the temporary folder, so a failure still
  // leaves nothing behind.
  std::vector<std::string> carried = meshes.extra_files;
  if (!carried.empty()) carried.push_back("template.ply");
  g::WriteShapeCollectionOptions w;
  w.overwrite = args.overwrite;
  w.write_extra_files = [&](const std::string& tmp) {
    for (const std::string& name : carried) {
      const fs::path from = fs::path(args.in) / name;
      if (!fs::exists(from)) continue;
      fs::copy(from, fs::path(tmp) / name, fs::copy_options::recursive);
    }
    // The viewpoint of every partial cloud: (clouds, 3) unit vectors from the shape's centre.
    if (args.partial)
      g::write_npy((fs::path(tmp) / "view_directions.npy").string(),
                   g::make_npy_array<double>({directions.rows(), 3}, directions.data()));
  };
  ParentFolders parents(args.out);
  g::write_shape_collection(args.out, c, w);
  parents.keep();
  print_written("points", args.out, c, seconds_since(t0));
  return 0;
}

}  // namespace arapd::data
