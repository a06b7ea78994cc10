#include "geometry/io/write_point_set.h"

#include <fstream>
#include <iomanip>

#include "geometry/core/error.h"
#include "geometry/core/file_util.h"
#include "geometry/mesh/openmesh_convert.h"

namespace arapd::geometry {

void write_point_set(const std::string& path, const PointSet& points, int precision) {
  const std::string ext = detail::lower_extension(path);
  if (ext != ".ply" && ext != ".xyz") {
    throw InputError("write_point_set: '" + path + "' has extension '" + ext +
                     "', expected .ply or .xyz");
  }
  const bool normals = points.N.size() > 0;
  if (normals && points.N.rows() != points.P.rows()) {
    throw InputError("write_point_set: '" + path + "': " + std::to_string(points.P.rows()) +
                     " points but " + std::to_string(points.N.rows()) + " normals");
  }
  if (!points.P.allFinite() || (normals && !points.N.allFinite())) {
    throw InputError("write_point_set: '" + path + "': NaN/Inf values; nothing written");
  }
  if (ext == ".xyz") {
    write_file_atomically(path, [&](std::ostream& out) {
      out << std::setprecision(precision);
      for (Eigen::Index i = 0; i < points.P.rows(); ++i) {
        out << points.P(i, 0) << ' ' << points.P(i, 1) << ' ' << points.P(i, 2);
        if (normals) out << ' ' << points.N(i, 0) << ' ' << points.N(i, 1) << ' ' << points.N(i, 2);
        out << '\n';
      }
    });
    return;
  }
  detail::OmMesh om;
  om.request_vertex_normals();
  for (Eigen::Index i = 0; i < points.P.rows(); ++i) {
    const auto vh =
        om.add_vertex(detail::OmMesh::Point(points.P(i, 0), points.P(i, 1), points.P(i, 2)));
    if (normals) {
      om.set_normal(vh, detail::OmMesh::Normal(points.N(i, 0), points.N(i, 1), points.N(i, 2)));
    }
  }
  OpenMesh::IO::Options opt;
  if (normals) opt += OpenMesh::IO::Options::VertexNormal;
  write_file_atomically(path, [&](std::ostream& out) {
    detail::OpenMeshErrorCapture capture;
    if (!OpenMesh::IO::write_mesh(om, out, ext, opt, precision))
      throw OutputError("write_point_set: OpenMesh could not write '" + path + "'");
  });
}

}  // namespace arapd::geometry
