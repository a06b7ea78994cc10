#pragma once
// Shared fixtures for geometry tests: the seeded generators of geometry/core/random_shapes.h and a
// rigid transform of a point matrix.

#include <Eigen/Dense>

#include "geometry/core/random_shapes.h"
#include "geometry/core/types.h"

namespace arapd::geometry::testing {

using geometry::random_rotation;
using geometry::smooth_deform;
using geometry::sphere_points;

// Applies x -> R x + t to every row.
inline MatrixX3d rigid_transform(const MatrixX3d& p, const Eigen::Matrix3d& R,
                                 const Eigen::RowVector3d& t) {
  MatrixX3d q = p * R.transpose();
  q.rowwise() += t;
  return q;
}

}  // namespace arapd::geometry::testing
