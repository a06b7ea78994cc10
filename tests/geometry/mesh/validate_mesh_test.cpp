// Tests of validate_mesh: each kind of problem is found, counted, classed as error or warning,
// and named in the summary; a clean mesh passes.
#include <gtest/gtest.h>

#include <limits>
#include <string>

#include "geometry/core/error.h"
#include "geometry/mesh/icosphere.h"
#include "geometry/mesh/validate_mesh.h"

namespace arapd::geometry {
namespace {

TEST(ValidateMesh, CleanIcospherePasses) {
  const MeshReport r = validate_mesh(icosphere(4));
  EXPECT_TRUE(r.ok());
  EXPECT_TRUE(r.issues.empty());
  EXPECT_EQ(r.summary(), "no issues");
  EXPECT_NO_THROW(r.throw_if_errors("sphere"));
}

TEST(ValidateMesh, NonFiniteCoordinatesAreErrors) {
  TriMesh m = icosphere(2);
  m.V(5, 0) = std::numeric_limits<double>::quiet_NaN();
  m.V(9, 2) = std::numeric_limits<double>::infinity();
  const MeshReport r = validate_mesh(m);
  EXPECT_FALSE(r.ok());
  EXPECT_EQ(r.count(MeshIssueKind::kNonFiniteCoordinate), 2);
  EXPECT_EQ(r.issues.front().element, 5);
  try {
    r.throw_if_errors("shape_007.ply");
    FAIL();
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("shape_007.ply"), std::string::npos) << what;
    EXPECT_NE(what.find("NaN/Inf"), std::string::npos) << what;
    EXPECT_NE(what.find("vertex 5"), std::string::npos) << what;
  }
}

TEST(ValidateMesh, OutOfRangeIndexStopsTopologyChecks) {
  TriMesh m = icosphere(1);
  m.F(3, 1) = static_cast<Index>(m.V.rows());
  m.F(4, 0) = -1;
  const MeshReport r = validate_mesh(m);
  EXPECT_EQ(r.count(MeshIssueKind::kIndexOutOfRange), 2);
  EXPECT_FALSE(r.has(MeshIssueKind::kNonManifoldEdge));
  EXPECT_NE(r.summary().find("face 3 corner 1"), std::string::npos) << r.summary();
}

TEST(ValidateMesh, DegenerateFacesRepeatedAndZeroArea) {
  TriMesh m;
  m.V.resize(5, 3);
  m.V << 0, 0, 0, 1, 0, 0, 0, 1, 0, 2, 0, 0, 1, 1, 1;
  m.F.resize(3, 3);
  m.F << 0, 1, 2, 0, 1, 3, 2, 2, 4;  // face 1 collinear, face 2 repeats a vertex
  const MeshReport r = validate_mesh(m);
  EXPECT_EQ(r.count(MeshIssueKind::kDegenerateFace), 2);
  EXPECT_FALSE(r.ok());
  ValidateMeshOptions lenient;
  lenient.degenerate_face_is_error = false;
  const MeshReport w = validate_mesh(m, lenient);
  EXPECT_TRUE(w.ok());
  EXPECT_EQ(w.count(MeshIssueKind::kDegenerateFace), 2);
  EXPECT_NE(w.summary().find("warning: 2 degenerate faces"), std::string::npos) << w.summary();
}

TEST(ValidateMesh, DegenerateToleranceIsScaleFree) {
  for (double s : {1e-6, 1.0, 1e6}) {
    TriMesh m = icosphere(3);
    m.V *= s;
    EXPECT_TRUE(validate_mesh(m).ok()) << "scale " << s;
  }
}

TEST(ValidateMesh, NonManifoldEdgeAndIsolatedVertex) {
  TriMesh m;
  m.V.resize(6, 3);
  m.V << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, -1, 0, 0, 0, 1, 9, 9, 9;
  m.F.resize(3, 3);
  m.F << 0, 1, 2, 1, 0, 3, 0, 1, 4;  // edge (0, 1) in three faces; vertex 5 unused
  const MeshReport r = validate_mesh(m);
  EXPECT_EQ(r.count(MeshIssueKind::kNonManifoldEdge), 1);
  EXPECT_EQ(r.count(MeshIssueKind::kIsolatedVertex), 1);
  EXPECT_FALSE(r.ok());
  EXPECT_NE(r.summary().find("edge (0, 1) in 3 faces"), std::string::npos) << r.summary();
  EXPECT_NE(r.summary().find("warning: 1 isolated vertex"), std::string::npos) << r.summary();
}

TEST(ValidateMesh, OpenSurfaceIsFineEmptyIsNot) {
  TriMesh quad;
  quad.V.resize(4, 3);
  quad.V << 0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0;
  quad.F.resize(2, 3);
  quad.F << 0, 1, 2, 0, 2, 3;
  EXPECT_TRUE(validate_mesh(quad).ok());
  const MeshReport empty = validate_mesh(TriMesh{});
  EXPECT_FALSE(empty.ok());
  EXPECT_TRUE(empty.has(MeshIssueKind::kEmpty));
}

TEST(ValidateMesh, KeepsAFewMessagesButCountsAll) {
  TriMesh m = icosphere(3);
  for (Index i = 0; i < 40; ++i) m.V(i, 1) = std::numeric_limits<double>::quiet_NaN();
  ValidateMeshOptions o;
  o.max_messages_per_kind = 3;
  const MeshReport r = validate_mesh(m, o);
  EXPECT_EQ(r.count(MeshIssueKind::kNonFiniteCoordinate), 40);
  EXPECT_EQ(r.issues.size(), 3u);
}

}  // namespace
}  // namespace arapd::geometry
