// Tests of import_mesh_folder: mixed OBJ/PLY/OFF folders in name order, the first file whose
// connectivity differs named with how it differs, bad files, height normalization, and a
// write/read round trip of the imported collection.
#include "geometry/io/import_mesh_folder.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "geometry/io/write_mesh.h"
#include "geometry/mesh/icosphere.h"
#include "geometry/temp_folder_test.h"

namespace arapd::geometry {
namespace {

class ImportMeshFolder : public testing::TempFolderTest {
 protected:
  // Shape s: the icosphere stretched along y by 1 + s and shifted by s along x.
  TriMesh shape(int s) const {
    TriMesh m = icosphere(2);
    m.V.col(1) *= 1.0 + s;
    m.V.col(0).array() += s;
    return m;
  }
};

TEST_F(ImportMeshFolder, ReadsMixedFormatsInNameOrder) {
  const char* names[] = {"frame_00.obj", "frame_01.ply", "frame_02.off", "frame_03.obj"};
  for (int s = 3; s >= 0; --s) write_mesh(path(std::string("in/") + names[s]), shape(s));
  write_text("in/README.txt", "not a mesh");
  write_text("in/.hidden.obj", "garbage");
  const ShapeCollection c = import_mesh_folder(path("in"));
  ASSERT_EQ(c.shapes.num_shapes, 4);
  EXPECT_EQ(c.manifest.kind, CollectionKind::kMesh);
  EXPECT_EQ(c.manifest.name, "in");
  EXPECT_EQ(c.manifest.units, "as in source");
  EXPECT_EQ(c.manifest.family, "imported");
  EXPECT_FALSE(c.manifest.normalization.applied);
  EXPECT_EQ(c.manifest.shape_names,
            (std::vector<std::string>{names[0], names[1], names[2], names[3]}));
  EXPECT_EQ(c.template_mesh.F, icosphere(2).F);
  for (int s = 0; s < 4; ++s) {
    EXPECT_LT((c.shapes.shape(s).cast<double>() - shape(s).V).cwiseAbs().maxCoeff(), 1e-6) << s;
  }
  EXPECT_EQ(c.split.train.size() + c.split.test.size(), 4u);

  write_shape_collection(path("out"), c);
  const ShapeCollection r = read_shape_collection(path("out"));
  EXPECT_EQ(r.shapes.data, c.shapes.data);
  EXPECT_EQ(r.template_mesh.F, c.template_mesh.F);
  EXPECT_EQ(r.manifest.shape_names, c.manifest.shape_names);
}

TEST_F(ImportMeshFolder, NamesTheFirstFileThatDiffers) {
  write_mesh(path("in/a.obj"), shape(0));
  write_mesh(path("in/b.obj"), shape(1));
  TriMesh face_order = shape(2);
  face_order.F.row(7).swap(face_order.F.row(8));
  write_mesh(path("in/c.obj"), face_order);
  write_mesh(path("in/d.obj"), icosphere(3));  // also differs, but later
  expect_input_error([&] { import_mesh_folder(path("in")); }, "c.obj", "face 7 is (");
  expect_input_error([&] { import_mesh_folder(path("in")); }, "as in 'a.obj'");

  std::filesystem::remove(path("in/c.obj"));
  expect_input_error([&] { import_mesh_folder(path("in")); }, "d.obj",
                     "has 92 vertices, expected 42");

  TriMesh fewer = shape(0);
  fewer.F.conservativeResize(fewer.F.rows() - 1, 3);
  write_mesh(path("in/c.off"), fewer);
  expect_input_error([&] { import_mesh_folder(path("in")); }, "c.off", "79 faces, expected 80");
}

TEST_F(ImportMeshFolder, RejectsBadFolders) {
  std::filesystem::create_directories(path("empty"));
  expect_input_error([&] { import_mesh_folder(path("empty")); }, "empty", "no .obj");
  expect_input_error([&] { import_mesh_folder(path("missing")); }, "missing", "not a folder");

  write_mesh(path("nan/a.obj"), shape(0));
  write_text("nan/b.obj", "v 0 0 0\nv nan 1 0\nv 0 0 1\nf 1 2 3\n");
  expect_input_error([&] { import_mesh_folder(path("nan")); }, "b.obj");

  write_mesh(path("trunc/a.off"), shape(0));
  write_text("trunc/b.off", "OFF\n42 80 0\n0 0 0\n1 0 0\n");
  expect_input_error([&] { import_mesh_folder(path("trunc")); }, "b.off");

  write_mesh(path("emptyfile/a.ply"), shape(0));
  write_text("emptyfile/b.ply", "");
  expect_input_error([&] { import_mesh_folder(path("emptyfile")); }, "b.ply", "empty");
}

TEST_F(ImportMeshFolder, NormalizesMeanHeightAndRecordsIt) {
  for (int s = 0; s < 3; ++s) write_mesh(path("in/" + std::to_string(s) + ".obj"), shape(s));
  ImportOptions options;
  options.name = "tall";
  options.units = "mm";
  options.normalize = NormalizeHeightOptions{};  // 1.7 m along y
  const ShapeCollection c = import_mesh_folder(path("in"), options);
  // heights along y are 2 (1 + s) = 2, 4, 6: mean 4
  const double scale = 1.7 / 4.0;
  EXPECT_NEAR(c.manifest.normalization.scale, scale, 1e-12);
  EXPECT_TRUE(c.manifest.normalization.applied);
  EXPECT_EQ(c.manifest.normalization.source_units, "mm");
  EXPECT_EQ(c.manifest.normalization.up_axis, 1);
  EXPECT_EQ(c.manifest.normalization.target_height, 1.7);
  EXPECT_EQ(c.manifest.units, "m");
  EXPECT_EQ(c.manifest.name, "tall");
  double mean = 0;
  for (int s = 0; s < 3; ++s) {
    const auto y = c.shapes.shape(s).col(1);
    mean += (y.maxCoeff() - y.minCoeff()) / 3.0;
  }
  EXPECT_NEAR(mean, 1.7, 1e-5);
  EXPECT_LT((c.template_mesh.V - shape(0).V * scale).cwiseAbs().maxCoeff(), 1e-6);

  write_shape_collection(path("out"), c);
  const ShapeCollection r = read_shape_collection(path("out"));
  EXPECT_EQ(r.manifest.normalization.scale, c.manifest.normalization.scale);
  EXPECT_EQ(r.manifest.normalization.source_units, "mm");
  EXPECT_EQ(r.manifest.units, "m");
}

}  // namespace
}  // namespace arapd::geometry
