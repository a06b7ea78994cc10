// Tests of adjacency, edges, boundary_edges and graph_laplacian on small meshes and icospheres.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include <Eigen/Geometry>
#include <Eigen/SparseCore>

#include "geometry/core/error.h"
#include "geometry/mesh/adjacency.h"
#include "geometry/mesh/boundary_edges.h"
#include "geometry/mesh/edges.h"
#include "geometry/mesh/graph_laplacian.h"
#include "geometry/mesh/icosphere.h"

namespace arapd::geometry {
namespace {

MatrixX3i two_triangles() {
  MatrixX3i F(2, 3);
  F << 0, 1, 2, 0, 2, 3;
  return F;
}

TEST(Adjacency, TwoTrianglesRings) {
  const Adjacency adj = adjacency(two_triangles(), 5);
  ASSERT_EQ(adj.num_vertices(), 5);
  EXPECT_EQ(std::vector<Index>(adj.begin(0), adj.end(0)), (std::vector<Index>{1, 2, 3}));
  EXPECT_EQ(std::vector<Index>(adj.begin(1), adj.end(1)), (std::vector<Index>{0, 2}));
  EXPECT_EQ(std::vector<Index>(adj.begin(2), adj.end(2)), (std::vector<Index>{0, 1, 3}));
  EXPECT_EQ(adj.degree(4), 0);  // isolated vertex keeps an empty ring
  EXPECT_EQ(adj.num_directed_edges(), 10);
}

TEST(Adjacency, RejectsOutOfRangeIndex) {
  MatrixX3i F(1, 3);
  F << 0, 1, 7;
  EXPECT_THROW(adjacency(F, 3), InputError);
}

TEST(Edges, IcosphereCountsAndEuler) {
  for (int f : {1, 2, 5}) {
    const TriMesh m = icosphere(f);
    EXPECT_EQ(m.V.rows(), 10 * f * f + 2);
    EXPECT_EQ(m.F.rows(), 20 * f * f);
    const MatrixX2i E = edges(m.F);
    EXPECT_EQ(m.V.rows() - E.rows() + m.F.rows(), 2) << "frequency " << f;
    for (Eigen::Index k = 0; k < E.rows(); ++k) ASSERT_LT(E(k, 0), E(k, 1));
    EXPECT_EQ(boundary_edges(m.F).rows(), 0);
    // adjacency is symmetric and matches the edge count
    const Adjacency adj = adjacency(m.F, static_cast<Index>(m.V.rows()));
    EXPECT_EQ(adj.num_directed_edges(), 2 * E.rows());
  }
}

TEST(Icosphere, UnitRadiusOutwardFaces) {
  const TriMesh m = icosphere(4);
  for (Eigen::Index i = 0; i < m.V.rows(); ++i) EXPECT_NEAR(m.V.row(i).norm(), 1.0, 1e-12);
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    const Eigen::Vector3d a = m.V.row(m.F(f, 0)), b = m.V.row(m.F(f, 1)), c = m.V.row(m.F(f, 2));
    EXPECT_GT((b - a).cross(c - a).dot(a + b + c), 0.0) << "face " << f << " points inward";
  }
}

TEST(BoundaryEdges, OpenQuadHasFourOrientedEdges) {
  const MatrixX2i B = boundary_edges(two_triangles());
  ASSERT_EQ(B.rows(), 4);
  MatrixX2i expected(4, 2);
  expected << 0, 1, 1, 2, 2, 3, 3, 0;
  // same set, compare sorted by first vertex
  std::vector<std::pair<Index, Index>> got, want;
  for (int k = 0; k < 4; ++k) {
    got.emplace_back(B(k, 0), B(k, 1));
    want.emplace_back(expected(k, 0), expected(k, 1));
  }
  std::sort(want.begin(), want.end());
  EXPECT_EQ(got, want);
}

TEST(GraphLaplacian, KillsConstantsSymmetricDegreeDiagonal) {
  const TriMesh m = icosphere(3);
  const Adjacency adj = adjacency(m.F, static_cast<Index>(m.V.rows()));
  const Eigen::SparseMatrix<double> L = graph_laplacian(adj);
  const Eigen::VectorXd ones = Eigen::VectorXd::Ones(L.rows());
  EXPECT_LT((L * ones).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_EQ((Eigen::SparseMatrix<double>(L.transpose()) - L).norm(), 0.0);
  for (Index i = 0; i < adj.num_vertices(); ++i) EXPECT_EQ(L.coeff(i, i), adj.degree(i));
  // x^T L x = sum over undirected edges (x_i - x_j)^2
  Eigen::VectorXd x = Eigen::VectorXd::LinSpaced(L.rows(), -1.0, 2.0).array().sin();
  double sum = 0;
  const MatrixX2i E = edges(m.F);
  for (Eigen::Index k = 0; k < E.rows(); ++k) sum += std::pow(x(E(k, 0)) - x(E(k, 1)), 2);
  EXPECT_NEAR(x.dot(L * x), sum, 1e-9);
}

}  // namespace
}  // namespace arapd::geometry
