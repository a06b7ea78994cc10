#include "geometry/mesh/drop_small_components.h"

#include <algorithm>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "geometry/core/error.h"
#include "geometry/mesh/connected_components.h"

namespace arapd::geometry {

DroppedComponents drop_small_components(const TriMesh& mesh, double min_fraction) {
  if (!(min_fraction >= 0.0 && min_fraction <= 1.0)) {
    throw InputError("drop_small_components: min_fraction = " + std::to_string(min_fraction) +
                     " is outside [0, 1]");
  }
  const Index nv = static_cast<Index>(mesh.V.rows());
  const ConnectedComponents components = connected_components(mesh.F, nv);
  DroppedComponents out;
  if (components.count == 0) {
    out.mesh = mesh;
    return out;
  }
  std::vector<double> area(components.count, 0.0);
  for (Index f = 0; f < mesh.F.rows(); ++f) {
    const Eigen::RowVector3d a = mesh.V.row(mesh.F(f, 0)), b = mesh.V.row(mesh.F(f, 1)),
                             c = mesh.V.row(mesh.F(f, 2));
    area[components.face_component[f]] += 0.5 * (b - a).cross(c - a).norm();
  }
  const double threshold = min_fraction * *std::max_element(area.begin(), area.end());
  std::vector<char> keep(components.count);
  for (Index c = 0; c < components.count; ++c) {
    keep[c] = area[c] >= threshold;
    if (keep[c]) {
      ++out.kept;
    } else {
      ++out.dropped;
      out.dropped_area += area[c];
    }
  }
  // Renumber the vertices of kept triangles in their original order.
  std::vector<Index> new_index(nv, -1);
  Index kept_vertices = 0, kept_faces = 0;
  for (Index v = 0; v < nv; ++v) {
    const Index c = components.vertex_component[v];
    if (c >= 0 && keep[c]) new_index[v] = kept_vertices++;
  }
  for (Index f = 0; f < mesh.F.rows(); ++f) kept_faces += keep[components.face_component[f]];
  out.mesh.V.resize(kept_vertices, 3);
  out.mesh.F.resize(kept_faces, 3);
  for (Index v = 0; v < nv; ++v) {
    if (new_index[v] >= 0) out.mesh.V.row(new_index[v]) = mesh.V.row(v);
  }
  Index row = 0;
  for (Index f = 0; f < mesh.F.rows(); ++f) {
    if (!keep[components.face_component[f]]) continue;
    for (int k = 0; k < 3; ++k) out.mesh.F(row, k) = new_index[mesh.F(f, k)];
    ++row;
  }
  return out;
}

}  // namespace arapd::geometry
