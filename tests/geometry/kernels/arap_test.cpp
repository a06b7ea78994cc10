// Property tests of arap_energy and arap_hessian (appendix "Details of ARAPReg").
#include <gtest/gtest.h>

#include <random>

#include <Eigen/Dense>
#include <Eigen/SparseCore>

#include "geometry/core/error.h"
#include "geometry/kernels/arap_energy.h"
#include "geometry/kernels/arap_hessian.h"
#include "geometry/mesh/adjacency.h"
#include "geometry/mesh/icosphere.h"
#include "geometry/test_shapes.h"

namespace arapd::geometry {
namespace {

struct Fixture {
  MatrixX3d p;
  Adjacency adj;
};

// A smoothly deformed icosphere, so no ring is symmetric by accident.
Fixture deformed_sphere(int frequency, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  const TriMesh m = icosphere(frequency);
  return {testing::smooth_deform(m.V, rng, 0.3), adjacency(m.F, static_cast<Index>(m.V.rows()))};
}

Eigen::VectorXd flatten(const MatrixX3d& d) {
  return Eigen::Map<const Eigen::VectorXd>(d.data(), d.size());  // row-major = vertex-major
}

MatrixX3d unflatten(const Eigen::VectorXd& v) {
  return Eigen::Map<const MatrixX3d>(v.data(), v.size() / 3, 3);
}

// The six infinitesimal rigid motions d_i = t or d_i = w x p_i, as columns (3n x 6).
Eigen::MatrixXd rigid_motions(const MatrixX3d& p) {
  Eigen::MatrixXd R = Eigen::MatrixXd::Zero(3 * p.rows(), 6);
  for (Eigen::Index i = 0; i < p.rows(); ++i) {
    for (int k = 0; k < 3; ++k) {
      R(3 * i + k, k) = 1.0;
      const Eigen::Vector3d w = Eigen::Vector3d::Unit(k);
      R.block<3, 1>(3 * i, 3 + k) = w.cross(p.row(i).transpose());
    }
  }
  return R;
}

TEST(ArapHessian, SymmetricAndPositiveSemiDefiniteWithSixRigidNullVectors) {
  const Fixture f = deformed_sphere(2, 1);
  const Eigen::MatrixXd H = Eigen::MatrixXd(arap_hessian(f.p, f.adj));
  ASSERT_EQ(H.rows(), 3 * f.p.rows());
  EXPECT_LT((H - H.transpose()).cwiseAbs().maxCoeff(), 1e-12 * H.cwiseAbs().maxCoeff());
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(H);
  const Eigen::VectorXd lambda = eig.eigenvalues();
  const double scale = lambda.maxCoeff();
  EXPECT_GT(lambda.minCoeff(), -1e-10 * scale);
  int zeros = 0;
  for (Eigen::Index k = 0; k < lambda.size(); ++k) zeros += lambda(k) < 1e-9 * scale;
  EXPECT_EQ(zeros, 6) << "null space should be exactly the rigid motions";
  const Eigen::MatrixXd R = rigid_motions(f.p);
  EXPECT_LT((H * R).cwiseAbs().maxCoeff(), 1e-10 * scale);
}

TEST(ArapEnergy, RigidMotionsCostNothing) {
  const Fixture f = deformed_sphere(3, 2);
  const Eigen::MatrixXd R = rigid_motions(f.p);
  for (int k = 0; k < 6; ++k) {
    EXPECT_NEAR(arap_energy(f.p, unflatten(R.col(k)), f.adj), 0.0, 1e-20 * f.p.rows()) << k;
  }
  // and a combination of them with a large amplitude (the energy is a quadratic form)
  const Eigen::VectorXd mix = R * Eigen::VectorXd::LinSpaced(6, -3.0, 5.0);
  EXPECT_NEAR(arap_energy(f.p, unflatten(mix), f.adj), 0.0, 1e-16 * f.p.rows());
}

TEST(ArapHessian, QuadraticFormEqualsEnergy) {
  const Fixture f = deformed_sphere(3, 3);
  const Eigen::SparseMatrix<double> H = arap_hessian(f.p, f.adj);
  std::mt19937_64 rng(4);
  std::normal_distribution<double> g;
  for (int trial = 0; trial < 5; ++trial) {
    MatrixX3d d(f.p.rows(), 3);
    for (Eigen::Index i = 0; i < d.size(); ++i) d.data()[i] = 0.1 * g(rng);
    const Eigen::VectorXd v = flatten(d);
    const double e = arap_energy(f.p, d, f.adj);
    EXPECT_GT(e, 0.0);
    EXPECT_NEAR(v.dot(H * v), e, 1e-10 * e);
  }
}

TEST(ArapHessian, MatchesFiniteDifferencesOfEnergy) {
  const Fixture f = deformed_sphere(2, 5);
  const Eigen::SparseMatrix<double> H = arap_hessian(f.p, f.adj);
  std::mt19937_64 rng(6);
  std::normal_distribution<double> g;
  MatrixX3d d(f.p.rows(), 3);
  for (Eigen::Index i = 0; i < d.size(); ++i) d.data()[i] = 0.05 * g(rng);
  const Eigen::VectorXd v = flatten(d);
  const Eigen::VectorXd grad = 2.0 * (H * v);  // gradient of e = d^T Hbar d
  const double h = 1e-4;
  auto energy_at = [&](const Eigen::VectorXd& x) {
    return arap_energy(f.p, unflatten(x), f.adj);
  };
  for (Eigen::Index k = 0; k < v.size(); k += 7) {
    Eigen::VectorXd plus = v, minus = v;
    plus(k) += h;
    minus(k) -= h;
    const double fd = (energy_at(plus) - energy_at(minus)) / (2 * h);
    EXPECT_NEAR(fd, grad(k), 1e-6 * (1.0 + std::abs(grad(k)))) << "coordinate " << k;
    // second derivative along a coordinate axis: d2e/dk2 = 2 H_kk
    const double fd2 = (energy_at(plus) - 2 * energy_at(v) + energy_at(minus)) / (h * h);
    EXPECT_NEAR(fd2, 2.0 * H.coeff(k, k), 1e-4 * (1.0 + std::abs(H.coeff(k, k))));
  }
}

TEST(ArapHessianOperator, MatchesSparseMatrixOnBlocks) {
  for (int frequency : {1, 3, 7}) {
    const Fixture f = deformed_sphere(frequency, 7 + frequency);
    const Eigen::SparseMatrix<double> H = arap_hessian(f.p, f.adj);
    const ArapHessianOperator op(f.p, f.adj);
    for (int k : {1, 5, 64}) {
      const Eigen::MatrixXd X = Eigen::MatrixXd::Random(H.rows(), k);
      const Eigen::MatrixXd ref = H * X;
      EXPECT_LT((op.apply(X) - ref).cwiseAbs().maxCoeff(), 1e-10 * (1 + ref.cwiseAbs().maxCoeff()))
          << "frequency " << frequency << " k " << k;
    }
  }
}

TEST(ArapHessian, InvariantToScaleOfRestShape) {
  const Fixture f = deformed_sphere(2, 9);
  const Eigen::MatrixXd H = Eigen::MatrixXd(arap_hessian(f.p, f.adj));
  for (double s : {1e-6, 1e6}) {
    const Eigen::MatrixXd Hs = Eigen::MatrixXd(arap_hessian(s * f.p, f.adj));
    EXPECT_LT((Hs - H).norm(), 1e-8 * H.norm()) << "scale " << s;
  }
}

// A vertex whose ring is collinear (a straight polyline) leaves one rotation axis free: the
// pseudo-inverse must keep the form PSD and rigid motions in the null space.
TEST(ArapHessian, DegenerateCollinearRingsStayPsd) {
  MatrixX3d p(5, 3);
  for (int i = 0; i < 5; ++i) p.row(i) << 0.3 * i, 0.3 * i, 0.0;
  Adjacency adj;
  adj.offsets = {0, 1, 3, 5, 7, 8};
  adj.neighbors = {1, 0, 2, 1, 3, 2, 4, 3};  // path 0-1-2-3-4, single-neighbour ends
  const Eigen::MatrixXd H = Eigen::MatrixXd(arap_hessian(p, adj));
  EXPECT_TRUE(H.allFinite());
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(H);
  EXPECT_GT(eig.eigenvalues().minCoeff(), -1e-10 * eig.eigenvalues().maxCoeff());
  EXPECT_LT((H * rigid_motions(p)).cwiseAbs().maxCoeff(), 1e-10);
  // stretching the polyline along itself costs energy; the energy agrees with the form
  MatrixX3d d = p;
  const Eigen::VectorXd v = flatten(d);
  EXPECT_GT(arap_energy(p, d, adj), 0.1);
  EXPECT_NEAR(v.dot(H * v), arap_energy(p, d, adj), 1e-12);
  const ArapHessianOperator op(p, adj);
  EXPECT_LT((op.apply(v) - H * v).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(ArapHessian, RejectsMismatchedSizes) {
  const Fixture f = deformed_sphere(1, 10);
  const MatrixX3d wrong = MatrixX3d::Zero(f.p.rows() - 1, 3);
  EXPECT_THROW(arap_hessian(wrong, f.adj), InputError);
  EXPECT_THROW(arap_energy(f.p, wrong, f.adj), InputError);
  const ArapHessianOperator op(f.p, f.adj);
  EXPECT_THROW(op.apply(Eigen::MatrixXd::Zero(5, 2)), InputError);
}

}  // namespace
}  // namespace arapd::geometry
