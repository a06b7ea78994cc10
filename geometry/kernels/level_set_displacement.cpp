#include "geometry/kernels/level_set_displacement.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <Eigen/Geometry>

#include "geometry/core/error.h"
#include "geometry/kernels/arap_hessian.h"

namespace arapd::geometry {
namespace {

// An orthonormal basis (t1, t2) of the plane orthogonal to the unit vector n.
std::pair<Eigen::Vector3d, Eigen::Vector3d> tangent_basis(const Eigen::Vector3d& n) {
  Eigen::Index axis = 0;
  n.cwiseAbs().minCoeff(&axis);
  const Eigen::Vector3d t1 = n.cross(Eigen::Vector3d::Unit(axis)).normalized();
  return {t1, n.cross(t1)};
}

}  // namespace

LevelSetDisplacement::LevelSetDisplacement(const MatrixX3d& p, const Adjacency& adj,
                                           const MatrixX3d& a)
    : a_(a) {
  const Index n = adj.num_vertices();
  if (p.rows() != n || a.rows() != n)
    throw InputError("LevelSetDisplacement: p is " + std::to_string(p.rows()) + "x3 and a " +
                     std::to_string(a.rows()) + "x3, expected " + std::to_string(n) +
                     "x3 each (the adjacency's vertex count)");
  if (!p.allFinite() || !a.allFinite())
    throw InputError("LevelSetDisplacement: the mesh's vertices or gradients are not finite");
  if (n == 0) {
    problem_ = "the mesh is empty";
    return;
  }
  // A vertex where the gradient (nearly) vanishes has no defined normal: its constraint row is
  // degenerate and the KKT system singular (a critical point of g on the level set).
  std::vector<double> norms(static_cast<std::size_t>(n));
  for (Index i = 0; i < n; ++i) norms[std::size_t(i)] = a.row(i).norm();
  std::vector<double> sorted = norms;
  std::nth_element(sorted.begin(), sorted.begin() + n / 2, sorted.end());
  const double floor = 1e-6 * sorted[std::size_t(n / 2)];
  inverse_norm2_.resize(n);
  std::vector<Eigen::Triplet<double>> t;
  t.reserve(std::size_t(6 * n));
  for (Index i = 0; i < n; ++i) {
    const double norm = norms[std::size_t(i)];
    if (!(norm > floor) || !(norm > 0)) {
      problem_ = "the gradient of g vanishes at vertex " + std::to_string(i) +
                 " (|a| = " + std::to_string(norm) + ", median " +
                 std::to_string(sorted[std::size_t(n / 2)]) + "): singular constraint";
      return;
    }
    inverse_norm2_(i) = 1.0 / (norm * norm);
    const auto [t1, t2] = tangent_basis(a.row(i).transpose() / norm);
    for (int c = 0; c < 3; ++c) {
      t.emplace_back(3 * i + c, 2 * i, t1(c));
      t.emplace_back(3 * i + c, 2 * i + 1, t2(c));
    }
  }
  T_.resize(3 * n, 2 * n);
  T_.setFromTriplets(t.begin(), t.end());
  H_ = arap_hessian(p, adj);
  Eigen::SparseMatrix<double> reduced = T_.transpose() * H_ * T_;
  const double eps = 1e-10 * reduced.diagonal().mean();
  for (Index j = 0; j < 2 * n; ++j) reduced.coeffRef(j, j) += std::max(eps, 1e-300);
  reduced_.compute(reduced);
  if (reduced_.info() != Eigen::Success)
    problem_ = "the Cholesky factorization of the reduced KKT system failed (degenerate mesh)";
}

LevelSetDisplacement::Solution LevelSetDisplacement::solve(const Eigen::MatrixXd& r,
                                                           const Eigen::MatrixXd& f) const {
  if (!ok()) throw std::logic_error("LevelSetDisplacement::solve: " + problem_);
  const Index n = num_vertices();
  const bool has_r = r.size() > 0, has_f = f.size() > 0;
  if (!has_r && !has_f)
    throw std::invalid_argument("LevelSetDisplacement::solve: neither r nor f given");
  const Index k = has_r ? r.cols() : f.cols();
  if ((has_r && (r.rows() != 3 * n || r.cols() != k)) ||
      (has_f && (f.rows() != n || f.cols() != k)))
    throw std::invalid_argument("LevelSetDisplacement::solve: r must be " + std::to_string(3 * n) +
                                " x k and f " + std::to_string(n) + " x k for a mesh of " +
                                std::to_string(n) + " vertices");
  // d_0: each constraint met along its own normal.
  Eigen::MatrixXd d = Eigen::MatrixXd::Zero(3 * n, k);
  if (has_f)
    for (Index i = 0; i < n; ++i)
      d.middleRows(3 * i, 3) = a_.row(i).transpose() * (inverse_norm2_(i) * f.row(i));
  Eigen::MatrixXd residual = has_r ? Eigen::MatrixXd(r - H_ * d) : Eigen::MatrixXd(-(H_ * d));
  const Eigen::MatrixXd tangential = reduced_.solve(T_.transpose() * residual);
  d += T_ * tangential;
  residual = has_r ? Eigen::MatrixXd(r - H_ * d) : Eigen::MatrixXd(-(H_ * d));
  Solution s;
  s.lambda.resize(n, k);
  for (Index i = 0; i < n; ++i)
    s.lambda.row(i) = inverse_norm2_(i) * (a_.row(i) * residual.middleRows(3 * i, 3));
  s.d = std::move(d);
  return s;
}

}  // namespace arapd::geometry
