// Tests of make_point_collection on a small mesh collection (an icosphere, an ellipsoid and a
// bent copy): exact counts, unit outward normals, samples on the surface without noise and at
// the requested distance with it, partial views that keep only the side facing one viewpoint,
// independent samples per shape, determinism, manifest and bad input.
#include "geometry/collection/point_collection.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "geometry/core/error.h"
#include "geometry/core/random_shapes.h"
#include "geometry/mesh/icosphere.h"
#include "geometry/mesh/sample_surface.h"

namespace arapd::geometry {
namespace {

// Three shapes on one icosphere connectivity: the unit sphere, an ellipsoid translated by
// (2, 0, 0), and a smoothly deformed sphere.
ShapeCollection meshes() {
  ShapeCollection c;
  c.manifest.name = "spheres";
  c.manifest.units = "m";
  c.manifest.family = "test";
  c.manifest.source = "point_collection_test";
  c.manifest.parameter_names = {"a", "b"};
  c.template_mesh = icosphere(8);
  const Eigen::Index n = c.template_mesh.V.rows();
  c.shapes = ShapeStack(3, n);
  c.shapes.shape(0) = c.template_mesh.V.cast<float>();
  MatrixX3d e = c.template_mesh.V;
  e.col(0) = 1.5 * e.col(0).array() + 2.0;
  e.col(1) *= 0.6;
  c.shapes.shape(1) = e.cast<float>();
  std::mt19937_64 rng(5);
  c.shapes.shape(2) = smooth_deform(c.template_mesh.V, rng, 0.2, 5, false).cast<float>();
  c.params = RowMatrixXf::Random(3, 2);
  c.split = make_split(3, 0.34, 1);
  return c;
}

TriMesh mesh_of(const ShapeCollection& c, std::int64_t s) {
  return {c.shapes.shape(s).cast<double>(), c.template_mesh.F};
}

// Distance from p to triangle (a, b, c) (Ericson, Real-Time Collision Detection, 5.1.5).
double point_triangle_distance(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                               const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return (p - a).norm();
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return (p - b).norm();
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return (p - (a + d1 / (d1 - d3) * ab)).norm();
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return (p - c).norm();
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return (p - (a + d2 / (d2 - d6) * ac)).norm();
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    return (p - (b + (d4 - d3) / ((d4 - d3) + (d5 - d6)) * (c - b))).norm();
  }
  const double denom = 1.0 / (va + vb + vc);
  return (p - (a + ab * (vb * denom) + ac * (vc * denom))).norm();
}

double distance_to_mesh(const Eigen::Vector3d& p, const TriMesh& m) {
  double best = std::numeric_limits<double>::infinity();
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    best = std::min(best, point_triangle_distance(p, m.V.row(m.F(f, 0)).transpose(),
                                                  m.V.row(m.F(f, 1)).transpose(),
                                                  m.V.row(m.F(f, 2)).transpose()));
  }
  return best;
}

TEST(PointCollection, ExactCountsUnitNormalsAndTheManifest) {
  const ShapeCollection c = meshes();
  for (bool partial : {false, true}) {
    PointCollectionOptions o;
    o.points = 777;
    o.partial = partial;
    const ShapeCollection p = make_point_collection(c, o);
    EXPECT_NO_THROW(validate_shape_collection(p));
    EXPECT_EQ(p.manifest.kind, CollectionKind::kPoints);
    EXPECT_EQ(p.manifest.family, "test");
    EXPECT_EQ(p.manifest.units, "m");
    EXPECT_EQ(p.manifest.parameter_names, c.manifest.parameter_names);
    EXPECT_EQ(p.params, c.params);
    EXPECT_EQ(p.split.test, c.split.test);
    EXPECT_EQ(p.template_mesh.V.rows(), 0);
    ASSERT_EQ(p.shapes.num_shapes, 3);
    ASSERT_EQ(p.shapes.num_points, 777);
    ASSERT_EQ(p.normals.num_shapes, 3);
    ASSERT_EQ(p.normals.num_points, 777);
    for (std::int64_t s = 0; s < 3; ++s) {
      const auto N = p.normals.shape(s);
      EXPECT_LT((N.rowwise().norm().array() - 1.0f).abs().maxCoeff(), 1e-6f) << s;
    }
  }
}

TEST(PointCollection, WithoutNoiseSamplesLieOnTheSurfaceWithOutwardNormals) {
  const ShapeCollection c = meshes();
  PointCollectionOptions o;
  o.points = 300;
  o.seed = 11;
  const ShapeCollection p = make_point_collection(c, o);
  for (std::int64_t s = 0; s < 3; ++s) {
    const TriMesh m = mesh_of(c, s);
    const Eigen::RowVector3d centre = m.V.colwise().mean();
    for (Eigen::Index i = 0; i < p.shapes.num_points; ++i) {
      const Eigen::Vector3d x = p.shapes.shape(s).row(i).cast<double>().transpose();
      ASSERT_LT(distance_to_mesh(x, m), 1e-5) << "shape " << s << " point " << i;
      // Star-shaped about the centre: outward normals point away from it.
      EXPECT_GT(p.normals.shape(s).row(i).cast<double>().dot(x.transpose() - centre), 0.0);
    }
    // Exactly the samples of sample_surface with seed + shape index.
    SampleSurfaceOptions so;
    so.seed = o.seed + static_cast<std::uint64_t>(s);
    const PointSet direct = sample_surface(m, o.points, so);
    EXPECT_EQ(p.shapes.shape(s), direct.P.cast<float>()) << s;
  }
}

TEST(PointCollection, NoiseMovesSamplesOffTheSurfaceBySigma) {
  const ShapeCollection c = meshes();
  PointCollectionOptions o;
  o.points = 1000;
  o.noise = 0.01;
  const ShapeCollection p = make_point_collection(c, o);
  const TriMesh m = mesh_of(c, 0);
  double sum_sq = 0;
  for (Eigen::Index i = 0; i < p.shapes.num_points; ++i) {
    const double d = distance_to_mesh(p.shapes.shape(0).row(i).cast<double>().transpose(), m);
    sum_sq += d * d;
  }
  // The distance is the normal component of the noise: RMS sigma (about 2% sampling error).
  const double rms = std::sqrt(sum_sq / p.shapes.num_points);
  EXPECT_GT(rms, 0.8 * o.noise);
  EXPECT_LT(rms, 1.2 * o.noise);
}

TEST(PointCollection, PartialViewsKeepOnlyTheSideFacingOneViewpoint) {
  const ShapeCollection c = meshes();
  PointCollectionOptions o;
  o.points = 2000;
  o.partial = true;
  o.seed = 3;
  const ShapeCollection p = make_point_collection(c, o);
  Eigen::Vector3d first_view = Eigen::Vector3d::Zero();
  for (std::int64_t s = 0; s < 2; ++s) {
    // Shape 0 is the unit sphere: the viewpoint is at distance 3 x the box diagonal (~10.4),
    // so the kept samples form the cap n . d > 1 / 10.4 around the view direction d. The mean
    // normal estimates d (for a cap of half-angle ~84 degrees its length is ~0.5).
    const auto N = p.normals.shape(s).cast<double>();
    const Eigen::Vector3d mean = N.colwise().mean().transpose();
    if (s == 0) {
      EXPECT_GT(mean.norm(), 0.4);
      const Eigen::Vector3d d = mean.normalized();
      EXPECT_GT((N * d).minCoeff(), 0.0);
      // And the cap is filled: some samples are near its rim.
      EXPECT_LT((N * d).minCoeff(), 0.2);
      first_view = d;
    } else {
      // The ellipsoid: every kept normal lies in the open half-space of the mean normal.
      EXPECT_GT(mean.norm(), 0.3);
      EXPECT_GT((N * mean.normalized()).minCoeff(), -0.5);
      // Each shape draws its own viewpoint.
      EXPECT_LT(mean.normalized().dot(first_view), 0.999);
    }
  }
  // Without a partial view the normals average to about zero.
  o.partial = false;
  const ShapeCollection full = make_point_collection(c, o);
  EXPECT_LT(full.normals.shape(0).cast<double>().colwise().mean().norm(), 0.05);
}

// Several views per shape: cloud k * V + j is view j of shape k, view 0 the single view of
// views = 1; each view faces its own recorded direction; names, params and split follow.
TEST(PointCollection, ManyPartialViewsPerShapeRecordTheirViewpoints) {
  ShapeCollection c = meshes();
  c.split.train = {0, 2};
  c.split.test = {1};
  PointCollectionOptions o;
  o.points = 300;
  o.partial = true;
  o.seed = 4;
  const ShapeCollection one = make_point_collection(c, o);
  o.views = 3;
  MatrixX3d directions;
  const ShapeCollection p = make_point_collection(c, o, &directions);
  ASSERT_EQ(p.shapes.num_shapes, 9);
  ASSERT_EQ(directions.rows(), 9);
  EXPECT_EQ(p.split.train, (std::vector<std::int64_t>{0, 1, 2, 6, 7, 8}));
  EXPECT_EQ(p.split.test, (std::vector<std::int64_t>{3, 4, 5}));
  EXPECT_EQ(p.params.rows(), 9);
  EXPECT_EQ(p.params.row(4), c.params.row(1));
  ASSERT_EQ(p.manifest.shape_names.size(), 9u);
  EXPECT_EQ(p.manifest.attributes.at("points_views"), "3");
  for (std::int64_t k = 0; k < 3; ++k)
    EXPECT_EQ(p.shapes.shape(3 * k), one.shapes.shape(k)) << "view 0 of shape " << k;
  for (std::int64_t r = 0; r < 9; ++r) {
    EXPECT_NEAR(directions.row(r).norm(), 1.0, 1e-12);
    // On the unit sphere (shape 0) every kept normal faces the viewpoint's side.
    if (r < 3)
      EXPECT_GT((p.normals.shape(r).cast<double>() * directions.row(r).transpose()).minCoeff(),
                0.0);
  }
  EXPECT_LT(directions.row(0).dot(directions.row(1)), 0.999);  // views differ
  o.partial = false;
  EXPECT_THROW(make_point_collection(c, o), InputError);
}

TEST(PointCollection, DeterministicAndIndependentPerShape) {
  ShapeCollection c = meshes();
  c.shapes.shape(1) = c.shapes.shape(0);  // the same surface twice
  for (bool partial : {false, true}) {
    PointCollectionOptions o;
    o.points = 200;
    o.partial = partial;
    o.noise = 0.001;
    const ShapeCollection a = make_point_collection(c, o);
    const ShapeCollection b = make_point_collection(c, o);
    EXPECT_EQ(a.shapes.data, b.shapes.data);
    EXPECT_EQ(a.normals.data, b.normals.data);
    // No correspondence: the same surface gets other samples as another shape.
    EXPECT_GT((a.shapes.shape(0) - a.shapes.shape(1)).cwiseAbs().maxCoeff(), 0.01f);
    o.seed = 1;
    const ShapeCollection d = make_point_collection(c, o);
    EXPECT_NE(a.shapes.data, d.shapes.data);
  }
}

TEST(PointCollection, RejectsBadInput) {
  const ShapeCollection c = meshes();
  PointCollectionOptions o;
  o.points = 0;
  EXPECT_THROW(make_point_collection(c, o), InputError);
  o.points = 10;
  o.noise = -1;
  EXPECT_THROW(make_point_collection(c, o), InputError);
  o.noise = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(make_point_collection(c, o), InputError);
  o.noise = 0;
  const ShapeCollection points = make_point_collection(c, o);
  EXPECT_THROW(make_point_collection(points, o), InputError);
}

}  // namespace
}  // namespace arapd::geometry
