#include "geometry/io/read_point_set.h"

#include <cmath>
#include <fstream>
#include <sstream>
#include <vector>

#include "geometry/core/error.h"
#include "geometry/core/file_util.h"
#include "geometry/io/ply_header.h"
#include "geometry/mesh/openmesh_convert.h"

namespace arapd::geometry {
namespace {

PointSet read_xyz(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError("read_point_set: cannot open '" + path + "'");
  std::vector<double> values;
  int columns = -1;
  std::string line;
  for (long lineno = 1; std::getline(in, line); ++lineno) {
    const auto first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    std::istringstream words(line);
    std::vector<double> row;
    std::string word;
    while (words >> word) {
      char* end = nullptr;
      const double v = std::strtod(word.c_str(), &end);
      if (end == word.c_str() || *end != '\0') {
        throw InputError("read_point_set: '" + path + "' line " + std::to_string(lineno) + ": '" +
                         word + "' is not a number");
      }
      if (!std::isfinite(v)) {
        throw InputError("read_point_set: '" + path + "' line " + std::to_string(lineno) +
                         " has a non-finite value");
      }
      row.push_back(v);
    }
    if (row.size() != 3 && row.size() != 6) {
      throw InputError("read_point_set: '" + path + "' line " + std::to_string(lineno) + " has " +
                       std::to_string(row.size()) +
                       " values, expected 3 (x y z) or 6 (with normal)");
    }
    if (columns >= 0 && static_cast<int>(row.size()) != columns) {
      throw InputError("read_point_set: '" + path + "' line " + std::to_string(lineno) + " has " +
                       std::to_string(row.size()) + " values but earlier lines have " +
                       std::to_string(columns));
    }
    columns = static_cast<int>(row.size());
    values.insert(values.end(), row.begin(), row.end());
  }
  if (columns < 0) throw InputError("read_point_set: '" + path + "' has no points");
  const Eigen::Index n = static_cast<Eigen::Index>(values.size()) / columns;
  PointSet ps;
  ps.P.resize(n, 3);
  if (columns == 6) ps.N.resize(n, 3);
  for (Eigen::Index i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) ps.P(i, k) = values[i * columns + k];
    if (columns == 6) {
      for (int k = 0; k < 3; ++k) ps.N(i, k) = values[i * columns + 3 + k];
    }
  }
  return ps;
}

PointSet read_ply_points(const std::string& path) {
  // Through a stream of the checked bytes (geometry/io/ply_header.h).
  std::istringstream ply(detail::checked_ply_bytes("read_point_set", path));
  detail::OmMesh om;
  om.request_vertex_normals();
  OpenMesh::IO::Options opt = OpenMesh::IO::Options::VertexNormal;
  bool ok = false;
  std::string errors;
  {
    detail::OpenMeshErrorCapture capture;
    ok = OpenMesh::IO::read_mesh(om, ply, ".ply", opt);
    errors = capture.text();
  }
  if (!ok) {
    throw InputError("read_point_set: '" + path + "' could not be parsed as PLY" +
                     (errors.empty() ? std::string() : ": " + errors));
  }
  if (om.n_vertices() == 0) throw InputError("read_point_set: '" + path + "' has no points");
  PointSet ps;
  ps.P.resize(static_cast<Eigen::Index>(om.n_vertices()), 3);
  const bool normals = opt.check(OpenMesh::IO::Options::VertexNormal);
  if (normals) ps.N.resize(ps.P.rows(), 3);
  for (const auto vh : om.vertices()) {
    for (int k = 0; k < 3; ++k) {
      ps.P(vh.idx(), k) = om.point(vh)[k];
      if (normals) ps.N(vh.idx(), k) = om.normal(vh)[k];
    }
  }
  if (!ps.P.allFinite() || (normals && !ps.N.allFinite())) {
    throw InputError("read_point_set: '" + path + "' has NaN/Inf values");
  }
  return ps;
}

}  // namespace

PointSet read_point_set(const std::string& path) {
  const std::string ext = detail::lower_extension(path);
  if (ext != ".ply" && ext != ".xyz") {
    throw InputError("read_point_set: '" + path + "' has extension '" + ext +
                     "', expected .ply or .xyz");
  }
  detail::require_nonempty_file("read_point_set", path);
  return ext == ".xyz" ? read_xyz(path) : read_ply_points(path);
}

}  // namespace arapd::geometry
