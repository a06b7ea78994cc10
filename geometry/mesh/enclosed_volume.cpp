#include "geometry/mesh/enclosed_volume.h"

#include <string>

#include <Eigen/Geometry>

#include "geometry/core/error.h"

namespace arapd::geometry {

double enclosed_volume(const MatrixX3d& V, const MatrixX3i& F) {
  const Index nv = static_cast<Index>(V.rows());
  if (nv == 0 || F.rows() == 0) {
    if (F.rows() > 0) throw InputError("enclosed_volume: F has triangles but V has no vertices");
    return 0.0;
  }
  const Eigen::RowVector3d center = V.colwise().mean();
  double six_volume = 0;
  for (Index f = 0; f < F.rows(); ++f) {
    for (int c = 0; c < 3; ++c) {
      if (F(f, c) < 0 || F(f, c) >= nv) {
        throw InputError("enclosed_volume: F(" + std::to_string(f) + ", " + std::to_string(c) +
                         ") = " + std::to_string(F(f, c)) + " is outside [0, " +
                         std::to_string(nv) + ")");
      }
    }
    const Eigen::RowVector3d a = V.row(F(f, 0)) - center, b = V.row(F(f, 1)) - center,
                             c = V.row(F(f, 2)) - center;
    six_volume += a.dot(b.cross(c));
  }
  return six_volume / 6.0;
}

}  // namespace arapd::geometry
