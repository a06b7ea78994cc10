#include "geometry/io/write_mesh.h"

#include <ostream>
#include <string>

#include "geometry/core/error.h"
#include "geometry/core/file_util.h"
#include "geometry/mesh/openmesh_convert.h"

namespace arapd::geometry {

void write_mesh(const std::string& path, const TriMesh& mesh, const WriteMeshOptions& options) {
  const std::string ext = detail::lower_extension(path);
  if (ext != ".obj" && ext != ".ply" && ext != ".off") {
    throw InputError("write_mesh: '" + path + "' has extension '" + ext +
                     "', expected .obj, .ply or .off");
  }
  if (!mesh.V.allFinite()) {
    throw InputError("write_mesh: '" + path + "': mesh has NaN/Inf coordinates; nothing written");
  }
  const Index n = static_cast<Index>(mesh.V.rows());
  if (mesh.F.size() > 0 && (mesh.F.minCoeff() < 0 || mesh.F.maxCoeff() >= n)) {
    throw InputError("write_mesh: '" + path + "': face indices outside [0, " + std::to_string(n) +
                     "); nothing written");
  }
  // Build the OpenMesh face list directly on the half-edge structure is lossy for non-manifold
  // input; meshes that cannot be represented are rejected rather than silently changed.
  detail::OmMesh om;
  std::vector<detail::OmMesh::VertexHandle> vh(n);
  for (Index i = 0; i < n; ++i) {
    vh[i] = om.add_vertex(detail::OmMesh::Point(mesh.V(i, 0), mesh.V(i, 1), mesh.V(i, 2)));
  }
  {
    detail::OpenMeshErrorCapture capture;
    for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
      const auto fh = om.add_face(vh[mesh.F(f, 0)], vh[mesh.F(f, 1)], vh[mesh.F(f, 2)]);
      if (!fh.is_valid()) {
        throw InputError("write_mesh: '" + path + "': face " + std::to_string(f) +
                         " is degenerate or makes a non-manifold edge/vertex, which OpenMesh "
                         "cannot store; nothing written");
      }
    }
  }
  OpenMesh::IO::Options opt;
  if (options.binary && ext == ".ply") opt += OpenMesh::IO::Options::Binary;
  write_file_atomically(path, [&](std::ostream& out) {
    detail::OpenMeshErrorCapture capture;
    if (!OpenMesh::IO::write_mesh(om, out, ext, opt, options.precision))
      throw OutputError("write_mesh: OpenMesh could not write '" + path + "'");
  });
}

}  // namespace arapd::geometry
