#include "learn/mesh/mesh_hierarchy.h"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>

#include "geometry/core/error.h"
#include "geometry/mesh/icosphere.h"
#include "learn/learn_fixtures.h"

namespace arapd::learn {
namespace {

TEST(ChebyshevLaplacian, SymmetricWithSpectrumInMinusOneOne) {
  const geometry::TriMesh sphere = geometry::icosphere(3);
  const SparseMatrixd L = chebyshev_laplacian(sphere);
  const Eigen::MatrixXd dense = Eigen::MatrixXd(L);
  EXPECT_LT((dense - dense.transpose()).cwiseAbs().maxCoeff(), 1e-15);
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(dense);
  EXPECT_GE(eig.eigenvalues().minCoeff(), -1.0 - 1e-12);
  EXPECT_LE(eig.eigenvalues().maxCoeff(), 1.0 + 1e-12);
  // -D^{-1/2} A D^{-1/2} has eigenvalue -1 with eigenvector D^{1/2} 1 (a connected graph).
  EXPECT_NEAR(eig.eigenvalues().minCoeff(), -1.0, 1e-12);
  EXPECT_EQ(dense.diagonal().cwiseAbs().maxCoeff(), 0.0);
}

TEST(MeshHierarchy, LevelSizesAndSamplingMatrices) {
  const geometry::TriMesh& mesh = testing::small_human().template_mesh;
  const MeshHierarchy h = build_mesh_hierarchy(mesh, {4, 3, 1});
  ASSERT_EQ(h.num_levels(), 3);
  ASSERT_EQ(h.meshes.size(), 4u);
  geometry::Index n = static_cast<geometry::Index>(mesh.V.rows());
  const int factors[] = {4, 3, 1};
  for (int l = 0; l < 3; ++l) {
    const geometry::Index expected = (n + factors[l] - 1) / factors[l];
    EXPECT_EQ(h.num_vertices(l + 1), expected) << "level " << l + 1;
    EXPECT_EQ(h.down[l].rows(), expected);
    EXPECT_EQ(h.down[l].cols(), n);
    EXPECT_EQ(h.up[l].rows(), n);
    EXPECT_EQ(h.up[l].cols(), expected);
    EXPECT_EQ(h.laplacians[l + 1].rows(), expected);
    // Down-sampling picks the coarse mesh's vertices; up-sampling rows are convex weights.
    const geometry::MatrixX3d picked = h.down[l] * h.meshes[l].V;
    EXPECT_LT((picked - h.meshes[l + 1].V).cwiseAbs().maxCoeff(), 1e-12);
    const Eigen::VectorXd row_sums = h.up[l] * Eigen::VectorXd::Ones(expected);
    EXPECT_LT((row_sums.array() - 1.0).abs().maxCoeff(), 1e-12);
    // Up then down is the identity on the coarse level (kept vertices map to themselves).
    const Eigen::MatrixXd round_trip = Eigen::MatrixXd(h.down[l] * h.up[l]);
    EXPECT_LT((round_trip - Eigen::MatrixXd::Identity(expected, expected)).cwiseAbs().maxCoeff(),
              1e-12);
    n = expected;
  }
}

TEST(MeshHierarchy, RejectsLevelsBelowFourVertices) {
  const geometry::TriMesh sphere = geometry::icosphere(2);  // 42 -> 11 -> 3 vertices
  try {
    build_mesh_hierarchy(sphere, {4, 4, 4});
    FAIL() << "expected an InputError";
  } catch (const geometry::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("level 2"), std::string::npos) << e.what();
  }
  EXPECT_THROW(build_mesh_hierarchy(sphere, {0}), geometry::InputError);
}

// An open k by k grid of the unit square, two triangles a cell: a small template with a
// boundary, where quadric decimation runs out of legal collapses early.
geometry::TriMesh grid_patch(int k) {
  geometry::TriMesh m;
  m.V.resize(k * k, 3);
  for (int i = 0; i < k; ++i)
    for (int j = 0; j < k; ++j) m.V.row(i * k + j) << i / double(k - 1), j / double(k - 1), 0.0;
  m.F.resize(2 * (k - 1) * (k - 1), 3);
  int f = 0;
  for (int i = 0; i + 1 < k; ++i)
    for (int j = 0; j + 1 < k; ++j) {
      const int a = i * k + j, b = a + 1, c = a + k, d = c + 1;
      m.F.row(f++) << a, c, b;
      m.F.row(f++) << b, c, d;
    }
  return m;
}

// Issue 15 part 3: a template too small for the config's levels gets the levels it allows.
TEST(MeshHierarchy, AdaptsToSmallTemplatesAndSaysWhy) {
  const geometry::TriMesh sphere = geometry::icosphere(2);  // 42 -> 11 -> (3: too few)
  const AdaptedHierarchy a = build_mesh_hierarchy_adapted(sphere, {4, 4, 4});
  EXPECT_EQ(a.hierarchy.num_levels(), 1);
  EXPECT_EQ(a.hierarchy.num_vertices(1), 11);
  EXPECT_NE(a.stopped.find("allows 1 of the 3 pooling levels"), std::string::npos) << a.stopped;
  EXPECT_NE(a.stopped.find("level 2"), std::string::npos) << a.stopped;
  // Every factor usable: the same hierarchy as build_mesh_hierarchy, no note.
  const AdaptedHierarchy full = build_mesh_hierarchy_adapted(sphere, {4});
  EXPECT_EQ(full.hierarchy.num_levels(), 1);
  EXPECT_TRUE(full.stopped.empty());

  const geometry::TriMesh patch = grid_patch(9);  // 81 vertices with a boundary
  const AdaptedHierarchy p = build_mesh_hierarchy_adapted(patch, {2, 2, 2, 2, 2, 2});
  EXPECT_GE(p.hierarchy.num_levels(), 1);
  EXPECT_LT(p.hierarchy.num_levels(), 6);
  EXPECT_FALSE(p.stopped.empty());
  for (int l = 0; l < p.hierarchy.num_levels(); ++l)
    EXPECT_EQ(p.hierarchy.down[l].cols(), p.hierarchy.num_vertices(l));
}

TEST(MeshHierarchy, AdaptedNamesTheSettingWhenNoLevelFits) {
  const geometry::TriMesh patch = grid_patch(3);  // 9 vertices: 9 / 4 -> 3, below 4
  try {
    build_mesh_hierarchy_adapted(patch, {4, 4});
    FAIL() << "expected an InputError";
  } catch (const geometry::InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("autoencoder.pooling"), std::string::npos) << what;
    EXPECT_NE(what.find("9 vertices"), std::string::npos) << what;
  }
  EXPECT_THROW(build_mesh_hierarchy_adapted(patch, {0}), geometry::InputError);
}

}  // namespace
}  // namespace arapd::learn
