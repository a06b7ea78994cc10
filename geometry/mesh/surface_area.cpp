#include "geometry/mesh/surface_area.h"

#include <string>

#include <Eigen/Geometry>

#include "geometry/core/error.h"

namespace arapd::geometry {

double surface_area(const MatrixX3d& V, const MatrixX3i& F) {
  const Index nv = static_cast<Index>(V.rows());
  double twice_area = 0;
  for (Index f = 0; f < F.rows(); ++f) {
    for (int c = 0; c < 3; ++c) {
      if (F(f, c) < 0 || F(f, c) >= nv) {
        throw InputError("surface_area: F(" + std::to_string(f) + ", " + std::to_string(c) +
                         ") = " + std::to_string(F(f, c)) + " is outside [0, " +
                         std::to_string(nv) + ")");
      }
    }
    const Eigen::RowVector3d a = V.row(F(f, 0)), b = V.row(F(f, 1)), c = V.row(F(f, 2));
    twice_area += (b - a).cross(c - a).norm();
  }
  return 0.5 * twice_area;
}

}  // namespace arapd::geometry
