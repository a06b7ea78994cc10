#pragma once
// Shared fixtures for geometry tests: random rigid motions and smooth non-rigid deformations.

#include <cmath>
#include <random>

#include <Eigen/Dense>

#include "geometry/types.h"

namespace arapd::geometry::testing {

// A uniformly random proper rotation (det = +1).
inline Eigen::Matrix3d random_rotation(std::mt19937_64& rng) {
  std::normal_distribution<double> g;
  Eigen::Quaterniond q(g(rng), g(rng), g(rng), g(rng));
  return q.normalized().toRotationMatrix();
}

// q = R (p + sum_k a sin(w_k . p + phi_k) d_k) + t: smooth, low-frequency, non-rigid.
inline MatrixX3d smooth_deform(const MatrixX3d& p, std::mt19937_64& rng, double amplitude = 0.15,
                               int waves = 5, bool rotate = true) {
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> u(0.0, 2.0 * M_PI);
  MatrixX3d q = p;
  for (int k = 0; k < waves; ++k) {
    const Eigen::RowVector3d w(1.5 * g(rng), 1.5 * g(rng), 1.5 * g(rng));
    const Eigen::RowVector3d d = Eigen::RowVector3d(g(rng), g(rng), g(rng)).normalized();
    const double phase = u(rng);
    for (Eigen::Index i = 0; i < p.rows(); ++i) {
      q.row(i) += (amplitude / waves) * std::sin(p.row(i).dot(w) + phase) * d;
    }
  }
  if (rotate) {
    const Eigen::Matrix3d R = random_rotation(rng);
    q = (q * R.transpose()).eval();
  }
  return q;
}

// Applies x -> R x + t to every row.
inline MatrixX3d rigid_transform(const MatrixX3d& p, const Eigen::Matrix3d& R,
                                 const Eigen::RowVector3d& t) {
  MatrixX3d q = p * R.transpose();
  q.rowwise() += t;
  return q;
}

}  // namespace arapd::geometry::testing
