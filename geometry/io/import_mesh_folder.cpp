#include "geometry/io/import_mesh_folder.h"

#include <algorithm>
#include <filesystem>
#include <vector>

#include "geometry/core/error.h"
#include "geometry/core/file_util.h"
#include "geometry/io/read_mesh.h"

namespace arapd::geometry {
namespace {

namespace fs = std::filesystem;

std::string face_string(const MatrixX3i& F, Eigen::Index f) {
  return "(" + std::to_string(F(f, 0)) + ", " + std::to_string(F(f, 1)) + ", " +
         std::to_string(F(f, 2)) + ")";
}

}  // namespace

ShapeCollection import_mesh_folder(const std::string& dir, const ImportOptions& options) {
  if (!fs::is_directory(dir)) {
    throw InputError("import_mesh_folder: '" + dir + "' is not a folder");
  }
  std::vector<fs::path> files;
  for (const auto& entry : fs::directory_iterator(dir)) {
    const std::string name = entry.path().filename().string();
    const std::string ext = detail::lower_extension(name);
    if (name.empty() || name[0] == '.' || entry.is_directory()) continue;
    if (ext == ".obj" || ext == ".ply" || ext == ".off") files.push_back(entry.path());
  }
  if (files.empty()) {
    throw InputError("import_mesh_folder: '" + dir + "' has no .obj, .ply or .off files");
  }
  std::sort(files.begin(), files.end(), [](const fs::path& a, const fs::path& b) {
    return a.filename().string() < b.filename().string();
  });

  ShapeCollection c;
  c.manifest.kind = CollectionKind::kMesh;
  c.template_mesh = read_mesh(files[0].string());
  const TriMesh& t = c.template_mesh;
  const std::string first = files[0].filename().string();
  const auto S = static_cast<std::int64_t>(files.size());
  c.shapes = ShapeStack(S, t.V.rows());
  c.shapes.shape(0) = t.V.cast<float>();
  c.manifest.shape_names.push_back(first);
  for (std::int64_t s = 1; s < S; ++s) {
    const std::string path = files[s].string();
    const std::string name = files[s].filename().string();
    const TriMesh m = read_mesh(path);
    const std::string where = "import_mesh_folder: '" + path + "'";
    const std::string as_first = " as in '" + first + "' (the first file)";
    if (m.V.rows() != t.V.rows()) {
      throw InputError(where + " has " + std::to_string(m.V.rows()) + " vertices, expected " +
                       std::to_string(t.V.rows()) + as_first);
    }
    if (m.F.rows() != t.F.rows()) {
      throw InputError(where + " has " + std::to_string(m.F.rows()) + " faces, expected " +
                       std::to_string(t.F.rows()) + as_first);
    }
    for (Eigen::Index f = 0; f < t.F.rows(); ++f) {
      if (m.F.row(f) != t.F.row(f)) {
        throw InputError(where + " face " + std::to_string(f) + " is " + face_string(m.F, f) +
                         ", expected " + face_string(t.F, f) + as_first);
      }
    }
    c.shapes.shape(s) = m.V.cast<float>();
    c.manifest.shape_names.push_back(name);
  }
  detail::finish_import(c, options, detail::default_collection_name(dir),
                        "mesh folder '" + dir + "' (" + std::to_string(S) + " files, " + first +
                            " .. " + c.manifest.shape_names.back() + ")");
  return c;
}

}  // namespace arapd::geometry
