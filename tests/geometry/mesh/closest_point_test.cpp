// Tests of closest_points_on_mesh: the KD-tree search equals the brute force over every
// triangle (same face, same distance) for points near, inside and far from a bumpy sphere;
// points on the surface are at distance 0; a point above a flat triangle is at its height;
// meshes without faces are refused.
#include "geometry/mesh/closest_point.h"

#include <gtest/gtest.h>

#include <random>

#include "geometry/core/error.h"
#include "geometry/mesh/icosphere.h"

namespace arapd::geometry {
namespace {

TEST(ClosestPoint, KdTreeSearchEqualsBruteForce) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  TriMesh mesh = icosphere(3);
  for (Index i = 0; i < mesh.V.rows(); ++i) mesh.V.row(i) *= 1.0 + 0.2 * u(rng);  // bumps
  for (const double scale : {0.3, 1.0, 1.1, 5.0}) {
    MatrixX3d points(257, 3);  // an awkward count
    for (Index i = 0; i < points.rows(); ++i)
      points.row(i) << scale * u(rng), scale * u(rng), scale * u(rng);
    const auto fast = closest_points_on_mesh(mesh, points);
    const auto slow = closest_points_on_mesh_brute_force(mesh, points);
    ASSERT_EQ(fast.size(), slow.size());
    for (std::size_t i = 0; i < fast.size(); ++i) {
      EXPECT_EQ(fast[i].face, slow[i].face) << "point " << i << " at scale " << scale;
      EXPECT_EQ(fast[i].distance, slow[i].distance);
      EXPECT_NEAR(fast[i].barycentric.sum(), 1.0, 1e-12);
      EXPECT_GE(fast[i].barycentric.minCoeff(), 0.0);
    }
  }
}

TEST(ClosestPoint, SurfacePointsAtZeroAndHeightAboveATriangle) {
  const TriMesh sphere = icosphere(2);
  MatrixX3d on(sphere.F.rows(), 3);
  for (Index f = 0; f < sphere.F.rows(); ++f)
    on.row(f) = 0.2 * sphere.V.row(sphere.F(f, 0)) + 0.3 * sphere.V.row(sphere.F(f, 1)) +
                0.5 * sphere.V.row(sphere.F(f, 2));
  for (const ClosestPoint& c : closest_points_on_mesh(sphere, on)) EXPECT_LT(c.distance, 1e-12);

  TriMesh flat;
  flat.V.resize(3, 3);
  flat.V << 0, 0, 0, 1, 0, 0, 0, 1, 0;
  flat.F.resize(1, 3);
  flat.F << 0, 1, 2;
  MatrixX3d p(3, 3);
  p << 0.25, 0.25, 0.7,  // above the face
      2.0, 0.0, 0.0,     // beyond vertex 1
      0.5, -1.0, 0.0;    // beside edge 01
  const auto c = closest_points_on_mesh(flat, p);
  EXPECT_NEAR(c[0].distance, 0.7, 1e-15);
  EXPECT_NEAR(c[0].barycentric[1], 0.25, 1e-15);
  EXPECT_NEAR(c[1].distance, 1.0, 1e-15);
  EXPECT_NEAR(c[1].barycentric[1], 1.0, 1e-15);
  EXPECT_NEAR(c[2].distance, 1.0, 1e-15);
  EXPECT_NEAR(c[2].barycentric[0], 0.5, 1e-15);

  EXPECT_THROW(closest_points_on_mesh(TriMesh{}, p), InputError);
}

}  // namespace
}  // namespace arapd::geometry
