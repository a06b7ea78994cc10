#include "geometry/kernels/arap_hessian.h"

#include <string>

#include <Eigen/Dense>

#include "geometry/core/error.h"

namespace arapd::geometry {
namespace {

Eigen::Matrix3d cross_matrix(const Eigen::Vector3d& e) {
  Eigen::Matrix3d m;
  m << 0, -e.z(), e.y(), e.z(), 0, -e.x(), -e.y(), e.x(), 0;
  return m;
}

void check_sizes(const char* what, const MatrixX3d& p, const Adjacency& adj) {
  if (p.rows() != adj.num_vertices()) {
    throw InputError(std::string(what) + ": p is " + std::to_string(p.rows()) + "x3, expected " +
                     std::to_string(adj.num_vertices()) + "x3 (the adjacency's vertex count)");
  }
}

// Pseudo-inverse of the symmetric PSD C_i = sum_j [e_ij]x^T [e_ij]x = sum_j (|e|^2 I - e e^T).
// Eigenvalues below 1e-12 of the largest are treated as zero (collinear or empty ring).
Eigen::Matrix3d ring_C_pinv(const MatrixX3d& p, const Adjacency& adj, Index i) {
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  for (const Index* j = adj.begin(i); j != adj.end(i); ++j) {
    const Eigen::Vector3d e = (p.row(i) - p.row(*j)).transpose();
    C += e.squaredNorm() * Eigen::Matrix3d::Identity() - e * e.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(C);
  const Eigen::Vector3d lambda = eig.eigenvalues();
  const double cutoff = 1e-12 * lambda.cwiseAbs().maxCoeff();
  Eigen::Vector3d inv;
  for (int k = 0; k < 3; ++k) inv(k) = lambda(k) > cutoff && lambda(k) > 0 ? 1.0 / lambda(k) : 0.0;
  return eig.eigenvectors() * inv.asDiagonal() * eig.eigenvectors().transpose();
}

}  // namespace

Eigen::SparseMatrix<double> arap_hessian(const MatrixX3d& p, const Adjacency& adj) {
  check_sizes("arap_hessian", p, adj);
  const Index n = adj.num_vertices();
  std::vector<Eigen::Triplet<double>> t;
  auto add_block = [&t](Index a, Index b, const Eigen::Matrix3d& m) {
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) t.emplace_back(3 * a + r, 3 * b + c, m(r, c));
    }
  };
  for (Index i = 0; i < n; ++i) {
    // 2 (L (x) I3)
    const double deg = adj.degree(i);
    add_block(i, i, 2.0 * deg * Eigen::Matrix3d::Identity());
    for (const Index* j = adj.begin(i); j != adj.end(i); ++j) {
      add_block(i, *j, -2.0 * Eigen::Matrix3d::Identity());
    }
    if (adj.degree(i) == 0) continue;
    // - B_{:,i} C_i^+ B_{:,i}^T: column block i of B has B_ii = sum_j [e_ij]x, B_ji = -[e_ij]x.
    const Eigen::Matrix3d Cp = ring_C_pinv(p, adj, i);
    std::vector<Index> rows{i};
    std::vector<Eigen::Matrix3d> Bcol{Eigen::Matrix3d::Zero()};
    for (const Index* j = adj.begin(i); j != adj.end(i); ++j) {
      const Eigen::Matrix3d ex = cross_matrix((p.row(i) - p.row(*j)).transpose());
      Bcol[0] += ex;
      rows.push_back(*j);
      Bcol.push_back(-ex);
    }
    for (std::size_t a = 0; a < rows.size(); ++a) {
      const Eigen::Matrix3d BaC = Bcol[a] * Cp;
      for (std::size_t b = 0; b < rows.size(); ++b) {
        add_block(rows[a], rows[b], -BaC * Bcol[b].transpose());
      }
    }
  }
  Eigen::SparseMatrix<double> H(3 * n, 3 * n);
  H.setFromTriplets(t.begin(), t.end());  // sums duplicate entries
  return H;
}

ArapHessianOperator::ArapHessianOperator(const MatrixX3d& p, const Adjacency& adj)
    : adj_(adj), p_(p) {
  check_sizes("ArapHessianOperator", p, adj);
  C_pinv_.resize(adj.num_vertices());
#pragma omp parallel for schedule(static)
  for (Index i = 0; i < adj.num_vertices(); ++i) C_pinv_[i] = ring_C_pinv(p_, adj_, i);
}

Eigen::MatrixXd ArapHessianOperator::apply(const Eigen::MatrixXd& X) const {
  const Index n = adj_.num_vertices();
  if (X.rows() != 3 * static_cast<Eigen::Index>(n)) {
    throw InputError("ArapHessianOperator::apply: X has " + std::to_string(X.rows()) +
                     " rows, expected 3 * #V = " + std::to_string(3 * n));
  }
  const Eigen::Index k = X.cols();
  // W_i = C_i^+ u_i with u_i = (B^T X)_i = sum_j [e_ij]x^T (X_i - X_j).
  Eigen::MatrixXd W(3 * n, k);
#pragma omp parallel for schedule(static)
  for (Index i = 0; i < n; ++i) {
    Eigen::MatrixXd u = Eigen::MatrixXd::Zero(3, k);
    for (const Index* j = adj_.begin(i); j != adj_.end(i); ++j) {
      const Eigen::Matrix3d ex = cross_matrix((p_.row(i) - p_.row(*j)).transpose());
      u.noalias() += ex.transpose() * (X.middleRows<3>(3 * i) - X.middleRows<3>(3 * *j));
    }
    W.middleRows<3>(3 * i).noalias() = C_pinv_[i] * u;
  }
  // Y = 2 (L (x) I3) X - B W, gathered per output vertex a (N is symmetric):
  // (B W)_a = sum_j [e_aj]x W_a - sum_{i in N(a)} [e_ia]x W_i.
  Eigen::MatrixXd Y(3 * n, k);
#pragma omp parallel for schedule(static)
  for (Index a = 0; a < n; ++a) {
    Eigen::MatrixXd y = 2.0 * adj_.degree(a) * X.middleRows<3>(3 * a);
    Eigen::Matrix3d sum_ex = Eigen::Matrix3d::Zero();
    for (const Index* j = adj_.begin(a); j != adj_.end(a); ++j) {
      y -= 2.0 * X.middleRows<3>(3 * *j);
      sum_ex += cross_matrix((p_.row(a) - p_.row(*j)).transpose());
      const Eigen::Matrix3d e_ia = cross_matrix((p_.row(*j) - p_.row(a)).transpose());
      y.noalias() += e_ia * W.middleRows<3>(3 * *j);
    }
    y.noalias() -= sum_ex * W.middleRows<3>(3 * a);
    Y.middleRows<3>(3 * a) = y;
  }
  return Y;
}

}  // namespace arapd::geometry
