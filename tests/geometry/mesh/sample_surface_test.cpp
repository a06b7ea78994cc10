// Tests of sample_surface: samples on the surface, uniform by area, unit outward normals,
// determinism, and input errors.
#include "geometry/mesh/sample_surface.h"

#include <gtest/gtest.h>

#include <cmath>

#include "geometry/core/error.h"
#include "geometry/mesh/icosphere.h"

namespace arapd::geometry {
namespace {

TEST(SampleSurface, SamplesLieOnTheIcosphere) {
  const int f = 8;
  const TriMesh m = icosphere(f);
  // A flat triangle inscribed in the unit sphere lies between the sphere and its plane, at
  // distance sqrt(1 - R^2) from the centre (R its circumradius, about e / sqrt(3) for these
  // near-equilateral triangles), so 1 - e^2 / 2 <= |p| <= 1 with e the longest edge (a loose
  // version of the chord tolerance 1 - sqrt(1 - R^2) ~ R^2 / 2).
  double e_max = 0;
  for (Eigen::Index t = 0; t < m.F.rows(); ++t) {
    for (int c = 0; c < 3; ++c) {
      e_max = std::max(e_max, (m.V.row(m.F(t, c)) - m.V.row(m.F(t, (c + 1) % 3))).norm());
    }
  }
  const PointSet s = sample_surface(m, 5000);
  ASSERT_EQ(s.P.rows(), 5000);
  ASSERT_EQ(s.N.rows(), 5000);
  for (Eigen::Index i = 0; i < s.P.rows(); ++i) {
    const double r = s.P.row(i).norm();
    EXPECT_LE(r, 1.0 + 1e-12);
    EXPECT_GE(r, 1.0 - e_max * e_max / 2);
  }
}

TEST(SampleSurface, UniformByArea) {
  const TriMesh m = icosphere(6);
  const int n = 40000;
  const PointSet s = sample_surface(m, n, {123, SampleNormals::kFace});
  // Each half-space through the centre holds half the area; the count of samples in it is
  // Binomial(n, 1/2) (the icosphere is symmetric under x -> -x etc.), sd = sqrt(n) / 2 = 100.
  for (int d = 0; d < 3; ++d) {
    const double above = double((s.P.col(d).array() > 0).count());
    EXPECT_NEAR(above / n, 0.5, 5.0 * 0.5 / std::sqrt(double(n))) << "axis " << d;
  }
  // A large cap: z > 0.5 is a quarter of the sphere's area (Archimedes: area ~ height).
  const double cap = double((s.P.col(2).array() > 0.5).count()) / n;
  EXPECT_NEAR(cap, 0.25, 0.02);
}

TEST(SampleSurface, UniformOnAMeshWithUnequalTriangles) {
  // A unit square (two triangles) and a right triangle of area 2: the fraction of samples on
  // each is its share of the area.
  TriMesh m;
  m.V.resize(7, 3);
  m.V << 0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0,  // square [0,1]^2
      2, 0, 0, 4, 0, 0, 2, 2, 0;              // right triangle of area 2 at x in [2, 4]
  m.F.resize(3, 3);
  m.F << 0, 1, 2, 0, 2, 3, 4, 5, 6;
  const int n = 30000;
  const PointSet s = sample_surface(m, n, {9, SampleNormals::kFace});
  const double right = double((s.P.col(0).array() >= 2).count()) / n;
  EXPECT_NEAR(right, 2.0 / 3.0, 5 * std::sqrt(2.0 / 9 / n));
  for (Eigen::Index i = 0; i < n; ++i) EXPECT_DOUBLE_EQ(s.N(i, 2), 1.0);  // +z, counter-clockwise
}

TEST(SampleSurface, NormalsAreUnitAndOutward) {
  const TriMesh m = icosphere(5);
  for (SampleNormals mode : {SampleNormals::kFace, SampleNormals::kInterpolatedVertex}) {
    const PointSet s = sample_surface(m, 3000, {7, mode});
    for (Eigen::Index i = 0; i < s.P.rows(); ++i) {
      EXPECT_NEAR(s.N.row(i).norm(), 1.0, 1e-12);
      // Outward: close to the radial direction on a sphere.
      EXPECT_GT(s.N.row(i).dot(s.P.row(i).normalized()), 0.98);
    }
  }
  // Interpolated vertex normals are smoother: closer to radial than face normals on average.
  const PointSet face = sample_surface(m, 3000, {7, SampleNormals::kFace});
  const PointSet vert = sample_surface(m, 3000, {7, SampleNormals::kInterpolatedVertex});
  double ef = 0, ev = 0;
  for (Eigen::Index i = 0; i < 3000; ++i) {
    ef += 1 - face.N.row(i).dot(face.P.row(i).normalized());
    ev += 1 - vert.N.row(i).dot(vert.P.row(i).normalized());
  }
  EXPECT_LT(ev, ef);
}

TEST(SampleSurface, DeterministicForASeed) {
  const TriMesh m = icosphere(3);
  const PointSet a = sample_surface(m, 100, {42, SampleNormals::kFace});
  const PointSet b = sample_surface(m, 100, {42, SampleNormals::kFace});
  const PointSet c = sample_surface(m, 100, {43, SampleNormals::kFace});
  EXPECT_EQ(a.P, b.P);
  EXPECT_EQ(a.N, b.N);
  EXPECT_NE(a.P, c.P);
  EXPECT_EQ(sample_surface(m, 0).P.rows(), 0);
}

TEST(SampleSurface, BadInputThrows) {
  TriMesh m = icosphere(1);
  EXPECT_THROW(sample_surface(m, -1), InputError);
  TriMesh no_faces;
  no_faces.V = m.V;
  EXPECT_THROW(sample_surface(no_faces, 10), InputError);
  TriMesh bad_index = m;
  bad_index.F(3, 1) = Index(m.V.rows());
  EXPECT_THROW(sample_surface(bad_index, 10), InputError);
  TriMesh nan = m;
  nan.V(0, 0) = std::nan("");
  EXPECT_THROW(sample_surface(nan, 10), InputError);
  TriMesh flat;
  flat.V = MatrixX3d::Zero(3, 3);
  flat.F.resize(1, 3);
  flat.F << 0, 1, 2;
  EXPECT_THROW(sample_surface(flat, 10), InputError);
}

}  // namespace
}  // namespace arapd::geometry
