// Coarse-to-fine sampling of an implicit function (issue 18): marching cubes of its grid equals
// marching cubes of the dense grid for signed distances (sphere, torus, two spheres), at a
// small fraction of the evaluations; a surface outside the box gives an empty mesh; bad
// options and non-finite values are refused.
#include "geometry/kernels/coarse_to_fine_grid.h"

#include <gtest/gtest.h>

#include <cmath>

#include "geometry/core/error.h"
#include "geometry/kernels/marching_cubes.h"

namespace arapd::geometry {
namespace {

GridFunction from(std::function<double(const Eigen::RowVector3d&)> sdf, std::int64_t* calls) {
  return [sdf, calls](const Eigen::Ref<const MatrixX3d>& p, Eigen::Ref<Eigen::VectorXf> v) {
    for (Eigen::Index r = 0; r < p.rows(); ++r) v[r] = float(sdf(p.row(r)));
    if (calls) *calls += p.rows();
  };
}

ScalarGrid dense(const std::function<double(const Eigen::RowVector3d&)>& sdf, const GridBox& box,
                 Index n) {
  ScalarGrid g(n, n, n, box);
  for (Index i = 0; i < n; ++i)
    for (Index j = 0; j < n; ++j)
      for (Index k = 0; k < n; ++k) g.at(i, j, k) = float(sdf(g.position(i, j, k)));
  return g;
}

TEST(CoarseToFineGrid, MeshEqualsTheDenseGridsAtAFractionOfTheEvaluations) {
  const std::vector<std::pair<const char*, std::function<double(const Eigen::RowVector3d&)>>>
      shapes = {
          {"sphere",
           [](const Eigen::RowVector3d& x) {
             return x.norm() - 0.61;
           }},
          {"torus",
           [](const Eigen::RowVector3d& x) {
             const double q = std::hypot(x[0], x[1]) - 0.5;
             return std::hypot(q, x[2]) - 0.17;
           }},
          {"two spheres",
           [](const Eigen::RowVector3d& x) {
             const Eigen::RowVector3d a(0.4, 0.1, 0.0), b(-0.45, -0.2, 0.1);
             return std::min((x - a).norm() - 0.3, (x - b).norm() - 0.25);
           }},
          // Smaller than a coarse cell and off its corners: no coarse sign change, so only the
          // children near a corner (|f| below the margin) find it.
          {"small sphere",
           [](const Eigen::RowVector3d& x) {
             return (x - Eigen::RowVector3d(0.13, -0.27, 0.31)).norm() - 0.08;
           }},
      };
  const Eigen::RowVector3d lo(-1, -1, -1), hi(1, 1.1, 0.9);
  for (const auto& [name, sdf] : shapes) {
    SCOPED_TRACE(name);
    CoarseToFineOptions o;
    o.coarse = 9;
    o.levels = 4;  // n = 8 * 16 + 1 = 129
    o.batch = 1000;
    std::int64_t calls = 0;
    const CoarseToFineGrid c = coarse_to_fine_grid(from(sdf, &calls), lo, hi, o);
    ASSERT_EQ(c.grid.nx, 129);
    EXPECT_EQ(c.dense_samples, 129 * 129 * 129);
    EXPECT_EQ(c.evaluations, calls);
    // Under 1/16 of the dense grid (the sphere: 125,175 of 2,146,689; 175,085 before only the
    // children near a corner were refined in cells without a sign change).
    EXPECT_LT(c.evaluations, c.dense_samples / 16) << c.evaluations;
    const TriMesh adaptive = marching_cubes(c.grid);
    const TriMesh reference = marching_cubes(dense(sdf, c.grid.box, 129));
    ASSERT_GT(reference.F.rows(), 500);
    ASSERT_EQ(adaptive.V.rows(), reference.V.rows());
    ASSERT_EQ(adaptive.F.rows(), reference.F.rows());
    EXPECT_EQ(adaptive.F, reference.F);
    EXPECT_EQ((adaptive.V - reference.V).cwiseAbs().maxCoeff(), 0.0);
  }
}

TEST(CoarseToFineGrid, NoSurfaceInTheBoxGivesAnEmptyMesh) {
  std::int64_t calls = 0;
  CoarseToFineOptions o;
  o.coarse = 5;
  o.levels = 3;
  const CoarseToFineGrid c = coarse_to_fine_grid(
      from([](const Eigen::RowVector3d& x) { return (x - Eigen::RowVector3d(5, 5, 5)).norm() - 1; },
           &calls),
      Eigen::RowVector3d(-1, -1, -1), Eigen::RowVector3d(1, 1, 1), o);
  EXPECT_EQ(c.evaluations, 5 * 5 * 5);  // nothing near the surface: the coarse level only
  EXPECT_EQ(marching_cubes(c.grid).F.rows(), 0);
}

TEST(CoarseToFineGrid, RefusesBadOptionsAndNonFiniteValues) {
  const auto f = from([](const Eigen::RowVector3d& x) { return x.norm() - 0.5; }, nullptr);
  const Eigen::RowVector3d lo(-1, -1, -1), hi(1, 1, 1);
  CoarseToFineOptions bad;
  bad.coarse = 1;
  EXPECT_THROW(coarse_to_fine_grid(f, lo, hi, bad), InputError);
  bad = {};
  bad.lipschitz = 0;
  EXPECT_THROW(coarse_to_fine_grid(f, lo, hi, bad), InputError);
  EXPECT_THROW(coarse_to_fine_grid(f, hi, lo), InputError);
  const auto nan =
      from([](const Eigen::RowVector3d& x) { return x[0] > 0.3 ? NAN : 1.0; }, nullptr);
  try {
    coarse_to_fine_grid(nan, lo, hi);
    FAIL() << "accepted a NaN";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("not finite"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace arapd::geometry
