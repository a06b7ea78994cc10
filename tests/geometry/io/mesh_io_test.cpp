// Tests of read_mesh / write_mesh / read_point_set / write_point_set: round trips in every
// format and clear errors (naming the file) on bad input, with no partial output.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include "geometry/core/error.h"
#include "geometry/io/read_mesh.h"
#include "geometry/io/read_point_set.h"
#include "geometry/io/write_mesh.h"
#include "geometry/io/write_point_set.h"
#include "geometry/mesh/icosphere.h"
#include "geometry/temp_folder_test.h"

namespace arapd::geometry {
namespace {

namespace fs = std::filesystem;

class MeshIo : public testing::TempFolderTest {};

TEST_F(MeshIo, RoundTripsEveryFormat) {
  TriMesh m = icosphere(3);
  m.V.col(0) *= 1.7;  // not a unit sphere, arbitrary units
  struct Case {
    std::string name;
    WriteMeshOptions options;
  };
  for (const Case& c : {Case{"a.obj", {false, 17}}, Case{"a.off", {false, 17}},
                        Case{"a.ply", {false, 17}}, Case{"b.ply", {true, 9}}}) {
    write_mesh(path(c.name), m, c.options);
    const TriMesh r = read_mesh(path(c.name));
    ASSERT_EQ(r.V.rows(), m.V.rows()) << c.name;
    ASSERT_EQ(r.F.rows(), m.F.rows()) << c.name;
    EXPECT_EQ(r.F, m.F) << c.name << ": connectivity and vertex order must survive";
    // OpenMesh's writers store float32 coordinates
    EXPECT_LT((r.V - m.V).cwiseAbs().maxCoeff(), 2e-7) << c.name;
  }
  EXPECT_EQ(files_in_dir(), 4u) << "no temporary files left behind";
}

TEST_F(MeshIo, ReadsPolygonsAsTrianglesAndIsolatedVertices) {
  write_text("quad.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 5 5 5\nf 1 2 3 4\n");
  const TriMesh m = read_mesh(path("quad.obj"));
  EXPECT_EQ(m.V.rows(), 5);
  EXPECT_EQ(m.F.rows(), 2);
}

TEST_F(MeshIo, MissingEmptyAndWrongExtension) {
  expect_input_error([&] { read_mesh(path("nope.obj")); }, "nope.obj", "does not exist");
  write_text("empty.ply", "");
  expect_input_error([&] { read_mesh(path("empty.ply")); }, "empty.ply", "empty");
  write_text("x.stl", "solid x\n");
  expect_input_error([&] { read_mesh(path("x.stl")); }, "x.stl", ".obj, .ply or .off");
}

TEST_F(MeshIo, TruncatedOffIsRejected) {
  write_text("t.off", "OFF\n4 2 0\n0 0 0\n1 0 0\n1 1 0\n");  // 3 of 4 vertices, no faces
  expect_input_error([&] { read_mesh(path("t.off")); }, "t.off");
}

// Issue 22: a header claiming billions of elements ended in std::bad_alloc without a file name.
TEST_F(MeshIo, HugeHeaderCountsAreRejectedBeforeAllocating) {
  write_text("huge.ply",
             "ply\nformat binary_little_endian 1.0\nelement vertex 3000000000\n"
             "property float x\nproperty float y\nproperty float z\nelement face 1\n"
             "property list uchar int vertex_indices\nend_header\n");
  expect_input_error([&] { read_mesh(path("huge.ply")); }, "huge.ply", "more than its");
  write_text("huge.off", "OFF\n3 2000000000 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  expect_input_error([&] { read_mesh(path("huge.off")); }, "huge.off", "2000000000 faces");
  // Counts that fit the file still read.
  write_text("ok.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  EXPECT_EQ(read_mesh(path("ok.off")).F.rows(), 1);
}

TEST_F(MeshIo, OutOfRangeAndRepeatedIndicesAreRejected) {
  write_text("bad.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n");
  expect_input_error([&] { read_mesh(path("bad.obj")); }, "bad.obj");
  write_text("rep.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 1\n");
  expect_input_error([&] { read_mesh(path("rep.off")); }, "rep.off");
  // OBJ declares no counts; OpenMesh dropped such a face without a word (issue 22 item 5).
  write_text("rep.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 4\n");
  expect_input_error([&] { read_mesh(path("rep.obj")); }, "rep.obj", "repeating a vertex index");
  write_text("rep.ply",
             "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
             "property float z\nelement face 2\nproperty list uchar int vertex_indices\n"
             "end_header\n0 0 0\n1 0 0\n0 1 0\n1 1 0\n3 0 1 2\n3 1 3 3\n");
  expect_input_error([&] { read_mesh(path("rep.ply")); }, "rep.ply", "repeating a vertex index");
}

// Found by the read_mesh fuzzer: OpenMesh's PLY reader looped forever on a header line of an
// unknown keyword ending in "element"; the header is checked before OpenMesh sees it.
TEST_F(MeshIo, MalformedPlyHeaderIsRejectedNotLoopedOn) {
  write_text("hdr.ply",
             "ply\nformat ascii 1.0\n#omment no face element\nelement vertex 1\n"
             "property float x\nproperty float y\nproperty float z\nend_header\n1 0 0\n");
  expect_input_error([&] { read_mesh(path("hdr.ply")); }, "hdr.ply", "line 3");
  write_text("noend.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n");
  expect_input_error([&] { read_mesh(path("noend.ply")); }, "noend.ply", "end_header");
  write_text("early.ply",
             "ply\nformat ascii 1.0\nproperty float x\nelement vertex 1\nend_header\n");
  expect_input_error([&] { read_mesh(path("early.ply")); }, "early.ply", "before any element");
  // Found by the read_point_set fuzzer: a count of 10^17 on an element of no data kept
  // OpenMesh reporting missing items for ever.
  write_text("count.ply",
             "ply\nformat ascii 1.0\nelement vhrtex 864419417374763689\nproperty float y\n"
             "end_header\n0\n");
  expect_input_error([&] { read_mesh(path("count.ply")); }, "count.ply", "more than its");
  // Comments may say anything: they are dropped before OpenMesh reads the header.
  write_text("comment.ply",
             "ply\nformat ascii 1.0\ncomment a face element\nelement vertex 3\n"
             "property float x\nproperty float y\nproperty float z\nelement face 1\n"
             "property list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n"
             "3 0 1 2\n");
  EXPECT_EQ(read_mesh(path("comment.ply")).F.rows(), 1);
}

// Found by the read_mesh fuzzer: OpenMesh asserted on an OBJ face corner without a vertex index.
TEST_F(MeshIo, ObjFaceCornersMustNameDefinedVertices) {
  write_text("corner.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf /2 2 3\n");
  expect_input_error([&] { read_mesh(path("corner.obj")); }, "corner.obj", "line 4");
  write_text("ahead.obj", "v 0 0 0\nv 1 0 0\nf 1 2 3\nv 0 1 0\n");
  expect_input_error([&] { read_mesh(path("ahead.obj")); }, "ahead.obj", "defined above");
  write_text("two.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n");
  expect_input_error([&] { read_mesh(path("two.obj")); }, "two.obj", "at least 3");
  write_text("relative.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3/1 -2/2 -1/3\n");
  EXPECT_EQ(read_mesh(path("relative.obj")).F.rows(), 1);
}

TEST_F(MeshIo, NonManifoldEdgeIsRejected) {
  // three triangles on the edge (0, 1)
  write_text("nm.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 -1 0\nv 0 0 1\nf 1 2 3\nf 2 1 4\nf 1 2 5\n");
  expect_input_error([&] { read_mesh(path("nm.obj")); }, "nm.obj", "non-manifold");
}

TEST_F(MeshIo, NonFiniteCoordinatesAreRejected) {
  write_text("nan.off", "OFF\n3 1 0\nnan 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  expect_input_error([&] { read_mesh(path("nan.off")); }, "nan.off", "line 3");
  write_text("inf.obj", "v 0 0 0\nv 1 -inf 0\nv 0 1 0\nf 1 2 3\n");
  expect_input_error([&] { read_mesh(path("inf.obj")); }, "inf.obj", "not a finite coordinate");
  TriMesh m = icosphere(1);
  m.V(3, 1) = std::numeric_limits<double>::infinity();
  expect_input_error([&] { write_mesh(path("inf.ply"), m); }, "inf.ply", "NaN/Inf");
  EXPECT_FALSE(fs::exists(path("inf.ply")));
  EXPECT_EQ(files_in_dir(), 2u);  // the two inputs, nothing else
}

TEST_F(MeshIo, UnwritableFolderLeavesNothing) {
  EXPECT_THROW(write_mesh((dir_ / "no/such/dir/a.obj").string(), icosphere(1)), std::runtime_error);
  EXPECT_EQ(files_in_dir(), 0u);
}

TEST_F(MeshIo, PointSetsRoundTripWithNormals) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> g;
  PointSet ps;
  ps.P.resize(1001, 3);
  ps.N.resize(1001, 3);
  for (Eigen::Index i = 0; i < ps.P.rows(); ++i) {
    ps.P.row(i) << g(rng), g(rng), g(rng);
    ps.N.row(i) = ps.P.row(i).normalized();
  }
  for (const std::string name : {"p.xyz", "p.ply"}) {
    write_point_set(path(name), ps, 17);
    const PointSet r = read_point_set(path(name));
    ASSERT_EQ(r.P.rows(), ps.P.rows()) << name;
    ASSERT_EQ(r.N.rows(), ps.N.rows()) << name;
    EXPECT_LT((r.P - ps.P).cwiseAbs().maxCoeff(), name == "p.xyz" ? 1e-12 : 1e-6) << name;
    EXPECT_LT((r.N - ps.N).cwiseAbs().maxCoeff(), 1e-6) << name;  // PLY normals are float
  }
  PointSet bare{ps.P, {}};
  write_point_set(path("bare.xyz"), bare);
  EXPECT_EQ(read_point_set(path("bare.xyz")).N.rows(), 0);
}

TEST_F(MeshIo, MalformedXyzNamesTheLine) {
  write_text("m.xyz", "# header\n0 0 0\n1 2\n");
  expect_input_error([&] { read_point_set(path("m.xyz")); }, "m.xyz", "line 3");
  write_text("w.xyz", "0 0 0\n1 two 3\n");
  expect_input_error([&] { read_point_set(path("w.xyz")); }, "w.xyz", "'two'");
  write_text("mix.xyz", "0 0 0\n1 2 3 0 0 1\n");
  expect_input_error([&] { read_point_set(path("mix.xyz")); }, "mix.xyz", "earlier lines");
}

}  // namespace
}  // namespace arapd::geometry
