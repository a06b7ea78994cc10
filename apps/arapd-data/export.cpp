// arapd-data export: one mesh or point-set file per shape, to look at a collection in any
// viewer. The folder is written under a temporary sibling name and renamed into place, so a
// failure leaves no partial output.
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <set>
#include <string>
#include <vector>

#include "commands.h"
#include "geometry/collection/shape_collection.h"
#include "geometry/core/error.h"
#include "geometry/io/write_mesh.h"
#include "geometry/io/write_point_set.h"

namespace arapd::data {

namespace fs = std::filesystem;
namespace g = arapd::geometry;
using g::InputError;

namespace {

std::string shape_file_name(std::int64_t s, const std::string& format) {
  char name[64];
  std::snprintf(name, sizeof(name), "shape_%05lld.%s", static_cast<long long>(s), format.c_str());
  return name;
}

// Moves the finished folder tmp to out, replacing an existing out (already checked to be empty
// or allowed to be overwritten) by two renames.
void move_into_place(const fs::path& tmp, const fs::path& out) {
  if (!fs::exists(out)) {
    fs::rename(tmp, out);
    return;
  }
  const fs::path old =
      out.parent_path() / ("." + out.filename().string() + ".old" + std::to_string(::getpid()));
  fs::remove_all(old);
  fs::rename(out, old);
  try {
    fs::rename(tmp, out);
  } catch (...) {
    fs::rename(old, out);
    throw;
  }
  fs::remove_all(old);
}

}  // namespace

int run_export(const ExportArgs& args) {
  check_output_folder("--out", args.out, args.overwrite, args.dir);
  const g::ShapeCollection c = g::read_shape_collection(args.dir);
  const bool mesh = c.manifest.kind == g::CollectionKind::kMesh;
  if (mesh && args.format == "xyz") {
    throw InputError("--format xyz: '" + args.dir +
                     "' holds meshes (kind \"mesh\"); expected --format ply or obj");
  }
  if (!mesh && args.format == "obj") {
    throw InputError("--format obj: '" + args.dir +
                     "' holds point clouds (kind \"points\"); expected --format ply or xyz");
  }

  std::vector<std::int64_t> selected =
      parse_shape_list("--shapes", args.shapes, c.shapes.num_shapes);
  if (args.split != "all") {
    const auto& part = args.split == "train" ? c.split.train : c.split.test;
    const std::set<std::int64_t> in_split(part.begin(), part.end());
    selected.erase(std::remove_if(selected.begin(), selected.end(),
                                  [&](std::int64_t s) { return in_split.count(s) == 0; }),
                   selected.end());
    if (selected.empty()) {
      throw InputError("--split " + args.split + ": none of the selected shapes (--shapes " +
                       args.shapes + ") is in the " + args.split + " split of '" + args.dir +
                       "/split.json' (" + std::to_string(part.size()) + " shapes)");
    }
  }

  ParentFolders parents(args.out);
  const fs::path out = fs::absolute(fs::path(args.out)).lexically_normal();
  const fs::path leaf = out.filename().empty() ? out.parent_path() : out;
  const fs::path tmp =
      leaf.parent_path() / ("." + leaf.filename().string() + ".tmp" + std::to_string(::getpid()));
  fs::remove_all(tmp);
  fs::create_directory(tmp);
  try {
    g::WriteMeshOptions mesh_options;
    mesh_options.binary = args.binary;
    for (std::int64_t s : selected) {
      const std::string path = (tmp / shape_file_name(s, args.format)).string();
      if (mesh) {
        g::TriMesh m{c.shapes.shape(s).cast<double>(), c.template_mesh.F};
        g::write_mesh(path, m, mesh_options);
      } else {
        g::PointSet p;
        p.P = c.shapes.shape(s).cast<double>();
        if (!c.normals.empty()) p.N = c.normals.shape(s).cast<double>();
        g::write_point_set(path, p);
      }
    }
    move_into_place(tmp, leaf);
  } catch (...) {
    std::error_code ec;
    fs::remove_all(tmp, ec);
    throw;
  }
  parents.keep();
  std::cout << "arapd-data export: wrote " << selected.size() << " " << args.format << " "
            << (mesh ? "meshes" : "point sets") << " (" << args.split << " split) to " << args.out
            << "\n";
  return 0;
}

}  // namespace arapd::data
