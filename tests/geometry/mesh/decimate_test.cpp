// Tests of decimate: exact target counts, preserved topology (closed genus 0, and genus 1),
// area, the kept-vertex map and the barycentric up-sampling data against a brute-force search,
// and rejection of non-manifold input.
#include "geometry/mesh/decimate.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "geometry/body/body_family.h"
#include "geometry/core/error.h"
#include "geometry/mesh/genus.h"
#include "geometry/mesh/genus0_check.h"
#include "geometry/mesh/icosphere.h"
#include "geometry/mesh/surface_area.h"
#include "geometry/mesh/validate_mesh.h"
#include "geometry/test_shapes.h"

namespace arapd::geometry {
namespace {

// Torus around z with n x m quads (2 n m triangles), major radius R, minor r, outward oriented.
TriMesh torus(int n, int m, double R, double r) {
  TriMesh t;
  t.V.resize(n * m, 3);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < m; ++j) {
      const double u = 2 * M_PI * i / n, v = 2 * M_PI * j / m;
      t.V.row(i * m + j) << (R + r * std::cos(v)) * std::cos(u),
          (R + r * std::cos(v)) * std::sin(u), r * std::sin(v);
    }
  }
  t.F.resize(2 * n * m, 3);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < m; ++j) {
      const int a = i * m + j, b = ((i + 1) % n) * m + j, c = ((i + 1) % n) * m + (j + 1) % m,
                d = i * m + (j + 1) % m;
      t.F.row(2 * (i * m + j)) << a, b, c;
      t.F.row(2 * (i * m + j) + 1) << a, c, d;
    }
  }
  return t;
}

// Closest distance from p to the triangle (a, b, c), by dense sampling-free brute force: the
// minimum over the face interior (projection) and the three edges.
double point_triangle_distance(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                               const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const auto segment = [&p](const Eigen::Vector3d& x, const Eigen::Vector3d& y) {
    const double t = std::clamp((p - x).dot(y - x) / (y - x).squaredNorm(), 0.0, 1.0);
    return (p - (x + t * (y - x))).norm();
  };
  double best = std::min({segment(a, b), segment(b, c), segment(c, a)});
  const Eigen::Vector3d n = (b - a).cross(c - a).normalized();
  const Eigen::Vector3d q = p - n * (p - a).dot(n);
  const bool inside = (b - a).cross(q - a).dot(n) >= 0 && (c - b).cross(q - b).dot(n) >= 0 &&
                      (a - c).cross(q - c).dot(n) >= 0;
  if (inside) best = std::min(best, std::abs((p - a).dot(n)));
  return best;
}

void expect_closed_genus0(const TriMesh& mesh) {
  const Genus0Check check = genus0_check(mesh.F);
  EXPECT_TRUE(check.ok) << check.reason;
  const MeshReport report = validate_mesh(mesh);
  EXPECT_TRUE(report.ok()) << report.summary();
}

// The kept map, D and U agree with the meshes; U reproduces kept vertices exactly and puts
// removed ones on the decimated surface.
void expect_consistent_sampling(const TriMesh& input, const Decimation& d) {
  const Index n_in = static_cast<Index>(input.V.rows());
  const Index n_out = static_cast<Index>(d.mesh.V.rows());
  ASSERT_EQ(static_cast<Index>(d.kept.size()), n_out);
  EXPECT_TRUE(std::is_sorted(d.kept.begin(), d.kept.end()));
  for (Index k = 0; k < n_out; ++k) EXPECT_EQ(d.mesh.V.row(k), input.V.row(d.kept[k]));
  const Eigen::SparseMatrix<double> D = d.downsampling_matrix(n_in);
  EXPECT_EQ(MatrixX3d(D * input.V), d.mesh.V);

  ASSERT_EQ(d.up_vertices.rows(), n_in);
  ASSERT_EQ(d.up_weights.rows(), n_in);
  EXPECT_GE(d.up_weights.minCoeff(), 0.0);
  EXPECT_LT((d.up_weights.rowwise().sum().array() - 1).abs().maxCoeff(), 1e-12);
  EXPECT_GE(d.up_vertices.minCoeff(), 0);
  EXPECT_LT(d.up_vertices.maxCoeff(), n_out);
  const Eigen::SparseMatrix<double> U = d.upsampling_matrix();
  const MatrixX3d up = U * d.mesh.V;
  for (Index k = 0; k < n_out; ++k) EXPECT_EQ(up.row(d.kept[k]), input.V.row(d.kept[k]));
}

TEST(Decimate, SphereHitsTargetExactlyAndStaysGenus0) {
  const TriMesh sphere = icosphere(26);  // 6762 vertices
  const double area = surface_area(sphere.V, sphere.F);
  for (const Index target : {3000, 1500, 300, 50}) {
    const Decimation d = decimate(sphere, target);
    EXPECT_EQ(d.mesh.V.rows(), target);
    EXPECT_EQ(d.mesh.F.rows(), 2 * target - 4);  // closed genus 0: F = 2 V - 4
    expect_closed_genus0(d.mesh);
    const double ratio = surface_area(d.mesh.V, d.mesh.F) / area;
    EXPECT_GT(ratio, target >= 300 ? 0.97 : 0.85) << "target " << target;
    EXPECT_LE(ratio, 1.0 + 1e-12);  // inscribed polyhedron of a convex surface
    expect_consistent_sampling(sphere, d);
  }
}

TEST(Decimate, SmoothlyDeformedSphere) {
  std::mt19937_64 rng(7);
  TriMesh shape = icosphere(20);
  shape.V = testing::smooth_deform(shape.V, rng, 0.3);
  const double area = surface_area(shape.V, shape.F);
  const Decimation d = decimate(shape, 1000);
  EXPECT_EQ(d.mesh.V.rows(), 1000);
  expect_closed_genus0(d.mesh);
  EXPECT_NEAR(surface_area(d.mesh.V, d.mesh.F) / area, 1.0, 0.03);
  expect_consistent_sampling(shape, d);
}

TEST(Decimate, TorusKeepsGenusOne) {
  const TriMesh t = torus(80, 40, 1.0, 0.35);
  const Decimation d = decimate(t, 400);
  EXPECT_EQ(d.mesh.V.rows(), 400);
  EXPECT_EQ(genus(d.mesh.F), std::vector<Index>{1});
  EXPECT_TRUE(validate_mesh(d.mesh).ok());
  EXPECT_NEAR(surface_area(d.mesh.V, d.mesh.F) / surface_area(t.V, t.F), 1.0, 0.05);
}

TEST(Decimate, UpsamplingFindsTheNearestTriangle) {
  std::mt19937_64 rng(3);
  TriMesh shape = icosphere(10);  // 1002 vertices
  shape.V = testing::smooth_deform(shape.V, rng, 0.4);
  const Decimation d = decimate(shape, 120);
  expect_consistent_sampling(shape, d);
  const MatrixX3d up = d.upsampling_matrix() * d.mesh.V;
  for (Index i = 0; i < shape.V.rows(); ++i) {
    double best = std::numeric_limits<double>::infinity();
    for (Index f = 0; f < d.mesh.F.rows(); ++f) {
      best = std::min(best, point_triangle_distance(shape.V.row(i).transpose(),
                                                    d.mesh.V.row(d.mesh.F(f, 0)).transpose(),
                                                    d.mesh.V.row(d.mesh.F(f, 1)).transpose(),
                                                    d.mesh.V.row(d.mesh.F(f, 2)).transpose()));
    }
    EXPECT_NEAR((up.row(i) - shape.V.row(i)).norm(), best, 1e-9) << "vertex " << i;
  }
}

TEST(Decimate, IsDeterministic) {
  std::mt19937_64 rng(11);
  TriMesh shape = icosphere(12);
  shape.V = testing::smooth_deform(shape.V, rng);
  const Decimation a = decimate(shape, 300), b = decimate(shape, 300);
  EXPECT_EQ(a.mesh.V, b.mesh.V);
  EXPECT_EQ(a.mesh.F, b.mesh.F);
  EXPECT_EQ(a.kept, b.kept);
  EXPECT_EQ(a.up_vertices, b.up_vertices);
  EXPECT_EQ(a.up_weights, b.up_weights);
}

TEST(Decimate, TargetAboveSizeReturnsInput) {
  const TriMesh sphere = icosphere(3);
  const Decimation d = decimate(sphere, 1000);
  EXPECT_EQ(d.mesh.V, sphere.V);
  EXPECT_EQ(d.mesh.F, sphere.F);
  expect_consistent_sampling(sphere, d);
}

TEST(Decimate, WithoutUpsamplingLeavesItEmpty) {
  DecimateOptions options;
  options.compute_upsampling = false;
  options.max_aspect_ratio = 0;
  options.max_normal_deviation_degrees = 0;
  const Decimation d = decimate(icosphere(8), 100, options);
  EXPECT_EQ(d.mesh.V.rows(), 100);
  EXPECT_EQ(d.up_vertices.rows(), 0);
  EXPECT_TRUE(genus0_check(d.mesh.F).ok);
}

TEST(Decimate, StrictAspectRatioFallsBackToReachTheTarget) {
  // Almost no collapse keeps every triangle this round; the second pass drops the bound.
  DecimateOptions options;
  options.max_aspect_ratio = 1.2;
  const Decimation d = decimate(icosphere(10), 200, options);
  EXPECT_EQ(d.mesh.V.rows(), 200);
  expect_closed_genus0(d.mesh);
}

TEST(Decimate, RejectsBadInput) {
  const TriMesh sphere = icosphere(4);
  EXPECT_THROW(decimate(sphere, 3), InputError);
  EXPECT_THROW(decimate(TriMesh{}, 10), InputError);

  TriMesh nan = sphere;
  nan.V(5, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(decimate(nan, 50), InputError);

  TriMesh out_of_range = sphere;
  out_of_range.F(0, 0) = static_cast<Index>(sphere.V.rows());
  EXPECT_THROW(decimate(out_of_range, 50), InputError);

  TriMesh isolated = sphere;
  isolated.V.conservativeResize(sphere.V.rows() + 1, 3);
  isolated.V.row(sphere.V.rows()) << 5, 5, 5;
  EXPECT_THROW(decimate(isolated, 50), InputError);

  // A fin: a third triangle on edge (F(0, 0), F(0, 1)).
  TriMesh fin = sphere;
  fin.V.conservativeResize(sphere.V.rows() + 1, 3);
  fin.V.row(sphere.V.rows()) << 3, 3, 3;
  fin.F.conservativeResize(sphere.F.rows() + 1, 3);
  fin.F.row(sphere.F.rows()) << sphere.F(0, 0), sphere.F(0, 1), static_cast<Index>(sphere.V.rows());
  EXPECT_THROW(decimate(fin, 50), InputError);

  // A pinch: two spheres sharing one vertex.
  TriMesh pinch;
  pinch.V.resize(2 * sphere.V.rows() - 1, 3);
  pinch.V.topRows(sphere.V.rows()) = sphere.V;
  const Eigen::RowVector3d shift = 2 * sphere.V.row(0);
  std::vector<Index> map(sphere.V.rows());
  Index next = static_cast<Index>(sphere.V.rows());
  for (Index v = 0; v < sphere.V.rows(); ++v) {
    if (v == 0) {
      map[v] = 0;
    } else {
      map[v] = next;
      pinch.V.row(next++) = sphere.V.row(v) * -1.0 + shift;
    }
  }
  pinch.F.resize(2 * sphere.F.rows(), 3);
  pinch.F.topRows(sphere.F.rows()) = sphere.F;
  for (Index f = 0; f < sphere.F.rows(); ++f) {
    // The point reflection has determinant -1: reverse the triangles to stay outward.
    pinch.F.row(sphere.F.rows() + f) << map[sphere.F(f, 0)], map[sphere.F(f, 2)],
        map[sphere.F(f, 1)];
  }
  EXPECT_THROW(decimate(pinch, 50), InputError);

  // Inconsistent orientation: one triangle flipped.
  TriMesh flipped = sphere;
  std::swap(flipped.F(0, 1), flipped.F(0, 2));
  EXPECT_THROW(decimate(flipped, 50), InputError);
}

TEST(Decimate, RejectedMessageNamesTheProblem) {
  TriMesh fin = icosphere(2);
  const Index n = static_cast<Index>(fin.V.rows());
  fin.V.conservativeResize(n + 1, 3);
  fin.V.row(n) << 3, 3, 3;
  fin.F.conservativeResize(fin.F.rows() + 1, 3);
  fin.F.row(fin.F.rows() - 1) << fin.F(0, 0), fin.F(0, 1), n;
  try {
    decimate(fin, 10);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("non-manifold edge"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace arapd::geometry

namespace arapd::geometry {
namespace {

// Regression: the animal template's chain of 4x reductions runs out of collapses under the
// aspect-ratio bound and finishes in a second pass, which crashed inside OpenMesh's quadric
// module on the deleted faces of the first pass (arapd-train on `animal` segfaulted).
TEST(Decimate, SecondPassAfterTheAspectRatioBoundOnTheAnimalTemplate) {
  BodyFamilyOptions options;  // as `arapd-data make animal --vertices 1500 --seed 1`
  options.family = FamilyKind::kAnimal;
  options.vertices = 1500;
  options.count = 2;
  options.seed = 1;
  TriMesh mesh = make_body_family(options).template_mesh;  // the crash was at 24 -> 6 vertices
  for (int level = 0; level < 4; ++level) {
    const Index target = (static_cast<Index>(mesh.V.rows()) + 3) / 4;
    const Decimation d = decimate(mesh, target, {});
    ASSERT_EQ(d.mesh.V.rows(), target) << "level " << level;
    ASSERT_EQ(static_cast<Index>(d.kept.size()), target);
    EXPECT_TRUE(std::is_sorted(d.kept.begin(), d.kept.end()));
    for (std::size_t k = 0; k < d.kept.size(); ++k)
      ASSERT_EQ(d.mesh.V.row(static_cast<Eigen::Index>(k)), mesh.V.row(d.kept[k]));
    EXPECT_EQ(genus(d.mesh.F), genus(mesh.F)) << "level " << level;
    mesh = d.mesh;
  }
}

}  // namespace
}  // namespace arapd::geometry
