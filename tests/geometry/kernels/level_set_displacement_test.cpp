// Tests of GenCorres' constraint solve (appendix "Details of GenCorres"): the displacement solves
// the paper's KKT system, is the feasible displacement of least ARAP energy, and recovers a rigid
// motion of the level set exactly.
#include <gtest/gtest.h>

#include <random>

#include <Eigen/Dense>

#include "geometry/core/error.h"
#include "geometry/kernels/arap_hessian.h"
#include "geometry/kernels/level_set_displacement.h"
#include "geometry/mesh/adjacency.h"
#include "geometry/mesh/icosphere.h"
#include "geometry/test_shapes.h"

namespace arapd::geometry {
namespace {

struct Surface {
  MatrixX3d p;
  Adjacency adj;
  MatrixX3d a;  // gradients: the deformed sphere's radial directions, perturbed and rescaled
};

Surface deformed_sphere(int frequency, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  const TriMesh m = icosphere(frequency);
  Surface s{testing::smooth_deform(m.V, rng, 0.3), adjacency(m.F, static_cast<Index>(m.V.rows())),
            MatrixX3d()};
  std::normal_distribution<double> normal;
  std::uniform_real_distribution<double> scale(0.5, 2.0);
  s.a.resize(s.p.rows(), 3);
  for (Index i = 0; i < s.p.rows(); ++i) {
    const Eigen::RowVector3d noise(normal(rng), normal(rng), normal(rng));
    s.a.row(i) = scale(rng) * ((s.p.row(i) - s.p.colwise().mean()).normalized() + 0.3 * noise);
  }
  return s;
}

Eigen::MatrixXd random_matrix(Index rows, Index cols, std::mt19937_64& rng) {
  std::normal_distribution<double> normal;
  Eigen::MatrixXd m(rows, cols);
  for (Index i = 0; i < m.size(); ++i) m.data()[i] = normal(rng);
  return m;
}

// The constraint rows C d: a_i . d_i per vertex and column.
Eigen::MatrixXd constraint_values(const MatrixX3d& a, const Eigen::MatrixXd& d) {
  Eigen::MatrixXd c(a.rows(), d.cols());
  for (Index i = 0; i < a.rows(); ++i) c.row(i) = a.row(i) * d.middleRows(3 * i, 3);
  return c;
}

TEST(LevelSetDisplacement, SolvesThePapersKktSystem) {
  // Against a dense solve of K [d; lambda] = [r; f] with K = [Hbar C^T; C 0] (eq.
  // Eq:Mesh:Parameterization), on fresh random gradients and right-hand sides.
  for (const std::uint64_t seed : {1u, 2u, 3u}) {
    const Surface s = deformed_sphere(2, seed);
    const Index n = s.p.rows();
    std::mt19937_64 rng(seed + 100);
    const Eigen::MatrixXd r = random_matrix(3 * n, 3, rng), f = random_matrix(n, 3, rng);
    const LevelSetDisplacement solver(s.p, s.adj, s.a);
    ASSERT_TRUE(solver.ok()) << solver.problem();
    const LevelSetDisplacement::Solution x = solver.solve(r, f);

    Eigen::MatrixXd K = Eigen::MatrixXd::Zero(4 * n, 4 * n);
    K.topLeftCorner(3 * n, 3 * n) = Eigen::MatrixXd(arap_hessian(s.p, s.adj));
    for (Index i = 0; i < n; ++i) {
      K.block(3 * n + i, 3 * i, 1, 3) = s.a.row(i);
      K.block(3 * i, 3 * n + i, 3, 1) = s.a.row(i).transpose();
    }
    Eigen::MatrixXd rhs(4 * n, 3);
    rhs << r, f;
    const Eigen::MatrixXd dense = K.fullPivLu().solve(rhs);
    EXPECT_LT((x.d - dense.topRows(3 * n)).norm(), 1e-6 * dense.topRows(3 * n).norm());
    EXPECT_LT((x.lambda - dense.bottomRows(n)).norm(), 1e-6 * dense.bottomRows(n).norm());
    EXPECT_LT((constraint_values(s.a, x.d) - f).cwiseAbs().maxCoeff(), 1e-10 * f.norm());
  }
}

TEST(LevelSetDisplacement, IsTheFeasibleDisplacementOfLeastArapEnergy) {
  const Surface s = deformed_sphere(3, 7);
  const Index n = s.p.rows();
  std::mt19937_64 rng(8);
  const Eigen::MatrixXd f = random_matrix(n, 1, rng);
  const LevelSetDisplacement solver(s.p, s.adj, s.a);
  ASSERT_TRUE(solver.ok()) << solver.problem();
  const Eigen::VectorXd d = solver.displacements(f).d;
  const Eigen::SparseMatrix<double> H = arap_hessian(s.p, s.adj);
  const double energy = d.dot(H * d);
  EXPECT_GT(energy, 0.0);
  // Any other feasible displacement: d plus a random tangential field (a_i . u_i = 0).
  for (int trial = 0; trial < 5; ++trial) {
    Eigen::VectorXd u = random_matrix(3 * n, 1, rng);
    for (Index i = 0; i < n; ++i) {
      const Eigen::Vector3d ai = s.a.row(i).transpose();
      u.segment<3>(3 * i) -= ai * (ai.dot(u.segment<3>(3 * i)) / ai.squaredNorm());
    }
    const Eigen::VectorXd other = d + 0.01 * u;
    EXPECT_LT((constraint_values(s.a, other) - f).cwiseAbs().maxCoeff(), 1e-10);
    EXPECT_GT(other.dot(H * other), energy);
  }
}

TEST(LevelSetDisplacement, RecoversARigidMotionOfTheLevelSet) {
  // g(x, z) = phi(R(z) x + t(z)): moving z moves the level set rigidly, and f_i = a_i . m_i for
  // the rigid velocity m_i = w x p_i + t is met with zero ARAP energy, so the solve returns m.
  const Surface s = deformed_sphere(3, 11);
  const Index n = s.p.rows();
  const Eigen::Vector3d w(0.3, -0.5, 0.2), t(0.1, 0.4, -0.7);
  Eigen::MatrixXd motion(3 * n, 1), f(n, 1);
  for (Index i = 0; i < n; ++i) {
    const Eigen::Vector3d m = w.cross(Eigen::Vector3d(s.p.row(i).transpose())) + t;
    motion.middleRows(3 * i, 3) = m;
    f(i, 0) = s.a.row(i).dot(m);
  }
  const LevelSetDisplacement solver(s.p, s.adj, s.a);
  ASSERT_TRUE(solver.ok()) << solver.problem();
  const LevelSetDisplacement::Solution x = solver.displacements(f);
  EXPECT_LT((x.d - motion).norm(), 1e-6 * motion.norm());
  // No energy to balance: the multipliers vanish.
  EXPECT_LT(x.lambda.norm(), 1e-6 * f.norm());
}

TEST(LevelSetDisplacement, AVanishingGradientIsReportedNotSolved) {
  Surface s = deformed_sphere(2, 5);
  s.a.row(7).setZero();
  const LevelSetDisplacement solver(s.p, s.adj, s.a);
  EXPECT_FALSE(solver.ok());
  EXPECT_NE(solver.problem().find("vertex 7"), std::string::npos) << solver.problem();
  EXPECT_THROW(solver.displacements(Eigen::MatrixXd::Ones(s.p.rows(), 1)), std::logic_error);
}

TEST(LevelSetDisplacement, MismatchedSizesAreInputErrors) {
  const Surface s = deformed_sphere(2, 5);
  EXPECT_THROW(LevelSetDisplacement(s.p.topRows(10), s.adj, s.a), InputError);
  MatrixX3d bad = s.a;
  bad(3, 1) = std::nan("");
  EXPECT_THROW(LevelSetDisplacement(s.p, s.adj, bad), InputError);
  const LevelSetDisplacement solver(s.p, s.adj, s.a);
  EXPECT_THROW(solver.displacements(Eigen::MatrixXd::Ones(s.p.rows() + 1, 1)),
               std::invalid_argument);
}

}  // namespace
}  // namespace arapd::geometry
