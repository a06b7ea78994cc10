// Tests of connected_components, drop_small_components, euler_characteristic, genus,
// surface_topology, genus0_check, surface_area, enclosed_volume and non_manifold_edges on closed,
// open, non-manifold, pinched and misoriented meshes. The suite is named after the unit
// (snake_case) for `ctest -R topology`.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "geometry/core/error.h"
#include "geometry/mesh/connected_components.h"
#include "geometry/mesh/drop_small_components.h"
#include "geometry/mesh/enclosed_volume.h"
#include "geometry/mesh/euler_characteristic.h"
#include "geometry/mesh/genus.h"
#include "geometry/mesh/genus0_check.h"
#include "geometry/mesh/icosphere.h"
#include "geometry/mesh/non_manifold_edges.h"
#include "geometry/mesh/surface_area.h"
#include "geometry/mesh/surface_topology.h"
#include "geometry/test_shapes.h"

namespace arapd::geometry {
namespace {

// Unit cube [0, 1]^3, 12 triangles, outward oriented.
TriMesh unit_cube() {
  TriMesh m;
  m.V.resize(8, 3);
  for (int c = 0; c < 8; ++c) m.V.row(c) << (c & 1), (c >> 1) & 1, (c >> 2) & 1;
  m.F.resize(12, 3);
  m.F << 0, 2, 1, 1, 2, 3,  // z = 0, normal -z
      4, 5, 6, 5, 7, 6,     // z = 1, normal +z
      0, 1, 4, 1, 5, 4,     // y = 0, normal -y
      2, 6, 3, 3, 6, 7,     // y = 1, normal +y
      0, 4, 2, 2, 4, 6,     // x = 0, normal -x
      1, 3, 5, 3, 7, 5;     // x = 1, normal +x
  return m;
}

// Torus around z with n x m quads (2 n m triangles), major radius R, minor r, outward oriented.
TriMesh torus(int n, int m, double R, double r) {
  TriMesh t;
  t.V.resize(n * m, 3);
  for (int a = 0; a < n; ++a) {
    for (int b = 0; b < m; ++b) {
      const double u = 2 * M_PI * a / n, v = 2 * M_PI * b / m;
      t.V.row(a * m + b) << (R + r * std::cos(v)) * std::cos(u),
          (R + r * std::cos(v)) * std::sin(u), r * std::sin(v);
    }
  }
  t.F.resize(2 * n * m, 3);
  for (int a = 0; a < n; ++a) {
    for (int b = 0; b < m; ++b) {
      const Index p = a * m + b, q = ((a + 1) % n) * m + b, p1 = a * m + (b + 1) % m,
                  q1 = ((a + 1) % n) * m + (b + 1) % m;
      t.F.row(2 * (a * m + b)) << p, q, q1;
      t.F.row(2 * (a * m + b) + 1) << p, q1, p1;
    }
  }
  return t;
}

// Concatenates meshes (vertex indices offset).
TriMesh concat(const TriMesh& a, const TriMesh& b, const Eigen::RowVector3d& shift) {
  TriMesh m;
  m.V.resize(a.V.rows() + b.V.rows(), 3);
  m.V << a.V, (b.V.rowwise() + shift);
  m.F.resize(a.F.rows() + b.F.rows(), 3);
  m.F << a.F, (b.F.array() + static_cast<Index>(a.V.rows())).matrix();
  return m;
}

TEST(Topology, IcosphereIsOneGenus0Sphere) {
  for (int f : {1, 2, 5}) {
    const TriMesh m = icosphere(f);
    EXPECT_EQ(euler_characteristic(m.F), 2);
    EXPECT_EQ(euler_characteristic(m.F, static_cast<Index>(m.V.rows())), 2);
    EXPECT_EQ(genus(m.F), std::vector<Index>{0});
    const Genus0Check check = genus0_check(m.F);
    EXPECT_TRUE(check.ok) << check.reason;
    EXPECT_TRUE(static_cast<bool>(check));
    EXPECT_EQ(check.failure, Genus0Failure::kNone);
    EXPECT_EQ(check.genus, 0);
    EXPECT_EQ(non_manifold_edges(m.F).edges.rows(), 0);
    const ConnectedComponents cc = connected_components(m.F, static_cast<Index>(m.V.rows()));
    EXPECT_EQ(cc.count, 1);
    // Inscribed in the unit sphere: area and volume below and close to 4 pi and 4/3 pi.
    const double area = surface_area(m.V, m.F), volume = enclosed_volume(m.V, m.F);
    EXPECT_LT(area, 4 * M_PI);
    EXPECT_LT(volume, 4.0 / 3.0 * M_PI);
    if (f == 5) {
      EXPECT_NEAR(area, 4 * M_PI, 0.02 * 4 * M_PI);
      EXPECT_NEAR(volume, 4.0 / 3.0 * M_PI, 0.03 * 4.0 / 3.0 * M_PI);
    }
  }
}

TEST(Topology, CubeAreaAndVolumeAreExactAndInvariant) {
  const TriMesh m = unit_cube();
  EXPECT_TRUE(genus0_check(m.F).ok);
  EXPECT_NEAR(surface_area(m.V, m.F), 6.0, 1e-14);
  EXPECT_NEAR(enclosed_volume(m.V, m.F), 1.0, 1e-14);
  // A rigid motion far from the origin changes nothing.
  std::mt19937_64 rng(3);
  const Eigen::Matrix3d R = testing::random_rotation(rng);
  const MatrixX3d moved = testing::rigid_transform(m.V, R, Eigen::RowVector3d(1e3, -2e3, 5e2));
  EXPECT_NEAR(enclosed_volume(moved, m.F), 1.0, 1e-9);
  EXPECT_NEAR(surface_area(moved, m.F), 6.0, 1e-9);
  // Scaling by s scales area by s^2 and volume by s^3, at both extremes.
  for (double s : {1e-6, 1e6}) {
    const MatrixX3d scaled = s * m.V;
    EXPECT_NEAR(surface_area(scaled, m.F) / (s * s), 6.0, 1e-12);
    EXPECT_NEAR(enclosed_volume(scaled, m.F) / (s * s * s), 1.0, 1e-12);
  }
  // Reversed orientation flips the volume's sign, not the area.
  MatrixX3i flipped = m.F;
  flipped.col(1).swap(flipped.col(2));
  EXPECT_NEAR(enclosed_volume(m.V, flipped), -1.0, 1e-14);
  EXPECT_NEAR(surface_area(m.V, flipped), 6.0, 1e-14);
  EXPECT_TRUE(genus0_check(flipped).ok);  // consistently (inward) oriented is still a sphere
}

TEST(Topology, CubeWithAHoleIsAnOpenDisk) {
  const TriMesh cube = unit_cube();
  MatrixX3i F = cube.F.bottomRows(10);    // drop the z = 0 face (two triangles)
  EXPECT_EQ(euler_characteristic(F), 1);  // a disk
  EXPECT_EQ(euler_characteristic(F, 8), 1);
  const NonManifoldEdges open = non_manifold_edges(F);
  EXPECT_EQ(open.edges.rows(), 4);  // the square rim
  for (Index c : open.face_count) EXPECT_EQ(c, 1);
  const Genus0Check check = genus0_check(F);
  EXPECT_FALSE(check.ok);
  EXPECT_EQ(check.failure, Genus0Failure::kBoundary);
  EXPECT_NE(check.reason.find("4 boundary"), std::string::npos) << check.reason;
  EXPECT_EQ(genus(F), std::vector<Index>{-1});
  const SurfaceTopology t = surface_topology(F);
  ASSERT_EQ(t.per_component.size(), 1u);
  EXPECT_EQ(t.per_component[0].num_boundary_edges, 4);
  EXPECT_EQ(t.per_component[0].num_non_manifold_vertices, 0);  // rim vertices are fans (paths)
}

TEST(Topology, ThreeTrianglesOnOneEdgeAreNonManifold) {
  MatrixX3i F(3, 3);
  F << 0, 1, 2, 1, 0, 3, 0, 1, 4;
  const NonManifoldEdges bad = non_manifold_edges(F);
  // Edge (0, 1) in three triangles, and the six rim edges in one each.
  ASSERT_EQ(bad.edges.rows(), 7);
  EXPECT_EQ(bad.edges(0, 0), 0);
  EXPECT_EQ(bad.edges(0, 1), 1);
  EXPECT_EQ(bad.face_count[0], 3);
  for (std::size_t k = 1; k < bad.face_count.size(); ++k) EXPECT_EQ(bad.face_count[k], 1);
  const Genus0Check check = genus0_check(F);
  EXPECT_EQ(check.failure, Genus0Failure::kNonManifoldEdge);
  EXPECT_EQ(surface_topology(F).per_component[0].num_non_manifold_edges, 1);
  EXPECT_EQ(euler_characteristic(F), 5 - 7 + 3);
}

TEST(Topology, TorusHasGenus1) {
  const TriMesh t = torus(48, 24, 1.0, 0.3);
  EXPECT_EQ(euler_characteristic(t.F), 0);
  EXPECT_EQ(genus(t.F), std::vector<Index>{1});
  const Genus0Check check = genus0_check(t.F);
  EXPECT_EQ(check.failure, Genus0Failure::kWrongEulerCharacteristic);
  EXPECT_EQ(check.genus, 1);
  EXPECT_EQ(check.euler_characteristic, 0);
  EXPECT_GT(enclosed_volume(t.V, t.F), 0);
  EXPECT_NEAR(enclosed_volume(t.V, t.F), 2 * M_PI * M_PI * 0.09, 0.02 * 2 * M_PI * M_PI * 0.09);
}

TEST(Topology, TwoSpheresAreTwoComponents) {
  const TriMesh a = icosphere(2);
  const TriMesh m = concat(a, icosphere(1), Eigen::RowVector3d(3, 0, 0));
  for (Connectivity c : {Connectivity::kSharedVertex, Connectivity::kSharedEdge}) {
    const ConnectedComponents cc = connected_components(m.F, static_cast<Index>(m.V.rows()), c);
    EXPECT_EQ(cc.count, 2);
    EXPECT_EQ(cc.face_component[0], 0);
    EXPECT_EQ(cc.face_component.back(), 1);
    EXPECT_EQ(cc.vertex_component[a.V.rows()], 1);
  }
  EXPECT_EQ(euler_characteristic(m.F), 4);
  EXPECT_EQ(genus(m.F), (std::vector<Index>{0, 0}));
  const Genus0Check check = genus0_check(m.F);
  EXPECT_EQ(check.failure, Genus0Failure::kMultipleComponents);
  EXPECT_EQ(check.num_components, 2);
  EXPECT_EQ(check.genus, -1);
  EXPECT_NEAR(enclosed_volume(m.V, m.F),
              enclosed_volume(a.V, a.F) + enclosed_volume(icosphere(1).V, icosphere(1).F), 1e-12);
}

TEST(Topology, SmallComponentsAreDroppedByAreaFraction) {
  // A unit sphere, a floater of radius 0.05 (area fraction 0.0025) ahead of it and one of
  // radius 0.5 (0.25) behind it, plus an unreferenced vertex at the end.
  const TriMesh big = icosphere(4);
  TriMesh tiny = icosphere(1), half = icosphere(2);
  tiny.V *= 0.05;
  half.V *= 0.5;
  const TriMesh a = concat(tiny, big, Eigen::RowVector3d(-3, 0, 0));
  TriMesh m = concat(a, half, Eigen::RowVector3d(3, 0, 0));
  m.V.conservativeResize(m.V.rows() + 1, 3);
  m.V.bottomRows(1) << 9, 9, 9;
  const double tiny_area = surface_area(tiny.V, tiny.F);

  const DroppedComponents d = drop_small_components(m, 0.01);
  EXPECT_EQ(d.kept, 2);
  EXPECT_EQ(d.dropped, 1);
  EXPECT_NEAR(d.dropped_area, tiny_area, 1e-12);
  // The big sphere and the half one, in their original order, the rest gone.
  ASSERT_EQ(d.mesh.V.rows(), big.V.rows() + half.V.rows());
  ASSERT_EQ(d.mesh.F.rows(), big.F.rows() + half.F.rows());
  EXPECT_TRUE(
      d.mesh.V.topRows(big.V.rows()).isApprox(big.V.rowwise() + Eigen::RowVector3d(-3, 0, 0)));
  EXPECT_EQ(d.mesh.F.topRows(big.F.rows()), big.F);
  EXPECT_EQ(genus(d.mesh.F), (std::vector<Index>{0, 0}));

  const DroppedComponents largest = drop_small_components(m, 1.0);
  EXPECT_EQ(largest.kept, 1);
  EXPECT_EQ(largest.dropped, 2);
  EXPECT_EQ(largest.mesh.F, big.F);

  // Fraction 0 keeps every component but still drops the unreferenced vertex.
  const DroppedComponents all = drop_small_components(m, 0.0);
  EXPECT_EQ(all.kept, 3);
  EXPECT_EQ(all.dropped, 0);
  EXPECT_EQ(all.mesh.V.rows(), m.V.rows() - 1);
  EXPECT_EQ(all.mesh.F, m.F);

  EXPECT_EQ(drop_small_components(TriMesh{}, 0.5).kept, 0);
  EXPECT_THROW(drop_small_components(m, 1.5), InputError);
  EXPECT_THROW(drop_small_components(m, -0.1), InputError);
}

TEST(Topology, PinchedSpheresAreRejected) {
  // Two tetrahedra sharing one vertex: one component by vertices, two by edges.
  MatrixX3i F(8, 3);
  F << 0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3,  // tetrahedron (0, 1, 2, 3)
      0, 5, 4, 0, 4, 6, 0, 6, 5, 4, 5, 6;   // tetrahedron (0, 4, 5, 6)
  EXPECT_EQ(connected_components(F, 7, Connectivity::kSharedVertex).count, 1);
  EXPECT_EQ(connected_components(F, 7, Connectivity::kSharedEdge).count, 2);
  EXPECT_EQ(non_manifold_edges(F).edges.rows(), 0);  // edge-manifold, yet not a surface at 0
  const Genus0Check check = genus0_check(F);
  EXPECT_EQ(check.failure, Genus0Failure::kNonManifoldVertex);
  EXPECT_EQ(surface_topology(F).per_component[0].num_non_manifold_vertices, 1);
  EXPECT_EQ(genus(F), std::vector<Index>{-1});

  // Two spheres glued at two vertices: one component with V - E + F = 2, but not a sphere.
  const TriMesh a = icosphere(1);
  TriMesh b = concat(a, a, Eigen::RowVector3d(2, 0, 0));
  // Glue vertex 0 and its antipode (not adjacent, so no edge is doubled).
  const Index n = static_cast<Index>(a.V.rows());
  Index far = 0;
  (a.V.rowwise() - a.V.row(0)).rowwise().squaredNorm().maxCoeff(&far);
  for (Index f = 0; f < b.F.rows(); ++f) {
    for (int c = 0; c < 3; ++c) {
      if (b.F(f, c) == n) b.F(f, c) = 0;
      if (b.F(f, c) == n + far) b.F(f, c) = far;
    }
  }
  EXPECT_EQ(euler_characteristic(b.F), 2);
  const Genus0Check glued = genus0_check(b.F);
  EXPECT_FALSE(glued.ok);
  EXPECT_EQ(glued.failure, Genus0Failure::kNonManifoldVertex);
}

TEST(Topology, MisorientedAndDegenerateFacesAreRejected) {
  TriMesh m = icosphere(2);
  m.F.row(5) = Eigen::RowVector3i(m.F(5, 0), m.F(5, 2), m.F(5, 1));
  Genus0Check check = genus0_check(m.F);
  EXPECT_EQ(check.failure, Genus0Failure::kMisorientedEdge);
  EXPECT_EQ(surface_topology(m.F).per_component[0].num_misoriented_edges, 3);
  EXPECT_EQ(genus(m.F), std::vector<Index>{-1});
  EXPECT_EQ(euler_characteristic(m.F), 2);  // chi alone cannot see it

  MatrixX3i F = icosphere(1).F;
  F(0, 2) = F(0, 1);
  EXPECT_EQ(genus0_check(F).failure, Genus0Failure::kDegenerateFace);
  EXPECT_EQ(genus0_check(MatrixX3i(0, 3)).failure, Genus0Failure::kEmpty);
  EXPECT_FALSE(genus0_check(MatrixX3i(0, 3)).ok);
}

TEST(Topology, IsolatedVerticesAndBadIndices) {
  const TriMesh m = icosphere(1);
  const Index n = static_cast<Index>(m.V.rows());
  // An unreferenced vertex: ignored by the one-argument form, counted (+1) by the other.
  EXPECT_EQ(euler_characteristic(m.F), 2);
  EXPECT_EQ(euler_characteristic(m.F, n + 1), 3);
  const ConnectedComponents cc = connected_components(m.F, n + 1);
  EXPECT_EQ(cc.count, 1);
  EXPECT_EQ(cc.vertex_component[n], -1);
  EXPECT_EQ(connected_components(MatrixX3i(0, 3), 4).count, 0);

  MatrixX3i bad = m.F;
  bad(3, 1) = n;
  EXPECT_THROW(connected_components(bad, n), InputError);
  EXPECT_THROW(euler_characteristic(bad, n), InputError);
  EXPECT_THROW(surface_area(m.V, bad), InputError);
  EXPECT_THROW(enclosed_volume(m.V, bad), InputError);
  bad(3, 1) = -1;
  EXPECT_THROW(euler_characteristic(bad), InputError);
  EXPECT_THROW(surface_topology(bad), InputError);
  EXPECT_THROW(genus0_check(bad), InputError);
  EXPECT_THROW(non_manifold_edges(bad), InputError);
}

}  // namespace
}  // namespace arapd::geometry
