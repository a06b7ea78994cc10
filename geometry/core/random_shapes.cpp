#include "geometry/core/random_shapes.h"

#include <cmath>

#include <Eigen/Geometry>

namespace arapd::geometry {

Eigen::Matrix3d random_rotation(std::mt19937_64& rng) {
  std::normal_distribution<double> g;
  Eigen::Quaterniond q(g(rng), g(rng), g(rng), g(rng));
  return q.normalized().toRotationMatrix();
}

MatrixX3d sphere_points(Eigen::Index n, std::mt19937_64& rng) {
  std::normal_distribution<double> g;
  MatrixX3d p(n, 3);
  for (Eigen::Index i = 0; i < n; ++i) {
    p.row(i) = Eigen::RowVector3d(g(rng), g(rng), g(rng)).normalized();
  }
  return p;
}

MatrixX3d smooth_deform(const MatrixX3d& p, std::mt19937_64& rng, double amplitude, int waves,
                        bool rotate) {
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
  if (rotate) q = (q * random_rotation(rng).transpose()).eval();
  return q;
}

}  // namespace arapd::geometry
