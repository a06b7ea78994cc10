// Tests of import_point_folder: XYZ and PLY clouds with and without normals, the fixed-count
// rule (equal counts or a seeded subsample), and clear errors for variable counts, mixed normals
// and bad files.
#include "geometry/io/import_point_folder.h"

#include <gtest/gtest.h>

#include <set>
#include <string>

#include "geometry/io/write_point_set.h"
#include "geometry/temp_folder_test.h"

namespace arapd::geometry {
namespace {

class ImportPointFolder : public testing::TempFolderTest {
 protected:
  // n points on a helix; normals along z when with_normals.
  static PointSet cloud(int n, double offset, bool with_normals) {
    PointSet p;
    p.P.resize(n, 3);
    for (int i = 0; i < n; ++i) p.P.row(i) << std::cos(i * 0.3), std::sin(i * 0.3), offset + i;
    if (with_normals) {
      p.N = MatrixX3d::Zero(n, 3);
      p.N.col(2).setOnes();
    }
    return p;
  }
};

TEST_F(ImportPointFolder, ReadsEqualCountsWithNormals) {
  write_point_set(path("in/b.ply"), cloud(20, 1.0, true));
  write_point_set(path("in/a.xyz"), cloud(20, 0.0, true));
  const ShapeCollection c = import_point_folder(path("in"));
  EXPECT_EQ(c.manifest.kind, CollectionKind::kPoints);
  ASSERT_EQ(c.shapes.num_shapes, 2);
  ASSERT_EQ(c.shapes.num_points, 20);
  ASSERT_EQ(c.normals.num_shapes, 2);
  EXPECT_EQ(c.manifest.shape_names, (std::vector<std::string>{"a.xyz", "b.ply"}));
  EXPECT_LT((c.shapes.shape(1).cast<double>() - cloud(20, 1.0, true).P).cwiseAbs().maxCoeff(),
            1e-5);
  EXPECT_EQ(c.normals.shape(0)(3, 2), 1.0f);

  write_shape_collection(path("out"), c);
  const ShapeCollection r = read_shape_collection(path("out"));
  EXPECT_EQ(r.shapes.data, c.shapes.data);
  EXPECT_EQ(r.normals.data, c.normals.data);
}

TEST_F(ImportPointFolder, SubsamplesToAFixedCountWithASeed) {
  write_point_set(path("in/a.xyz"), cloud(50, 0.0, false));
  write_point_set(path("in/b.xyz"), cloud(30, 100.0, false));
  expect_input_error([&] { import_point_folder(path("in")); }, "b.xyz",
                     "30 points, expected 50 as in 'a.xyz'");

  ImportPointFolderOptions options;
  options.num_points = 30;
  options.seed = 5;
  const ShapeCollection c = import_point_folder(path("in"), {}, options);
  ASSERT_EQ(c.shapes.num_points, 30);
  EXPECT_TRUE(c.normals.empty());
  // shape 0 is a subset of a.xyz's points in file order (z = index), shape 1 all of b.xyz
  std::set<float> z;
  for (int i = 0; i < 30; ++i) z.insert(c.shapes.shape(0)(i, 2));
  EXPECT_EQ(z.size(), 30u);
  for (int i = 1; i < 30; ++i) EXPECT_LT(c.shapes.shape(0)(i - 1, 2), c.shapes.shape(0)(i, 2));
  for (int i = 0; i < 30; ++i) EXPECT_EQ(c.shapes.shape(1)(i, 2), 100.0f + i);
  const ShapeCollection again = import_point_folder(path("in"), {}, options);
  EXPECT_EQ(again.shapes.data, c.shapes.data) << "same seed, same subset";
  options.seed = 6;
  EXPECT_NE(import_point_folder(path("in"), {}, options).shapes.data, c.shapes.data);

  options.num_points = 40;
  expect_input_error([&] { import_point_folder(path("in"), {}, options); }, "b.xyz",
                     "fewer than the 40");
}

TEST_F(ImportPointFolder, RejectsMixedNormalsAndBadFiles) {
  write_point_set(path("mixed/a.xyz"), cloud(10, 0.0, true));
  write_point_set(path("mixed/b.xyz"), cloud(10, 0.0, false));
  expect_input_error([&] { import_point_folder(path("mixed")); }, "b.xyz", "has no normals");

  write_point_set(path("nan/a.xyz"), cloud(3, 0.0, false));
  write_text("nan/b.xyz", "0 0 0\nnan 1 2\n3 4 5\n");
  expect_input_error([&] { import_point_folder(path("nan")); }, "b.xyz");

  write_point_set(path("empty/a.xyz"), cloud(3, 0.0, false));
  write_text("empty/b.xyz", "");
  expect_input_error([&] { import_point_folder(path("empty")); }, "b.xyz", "empty");

  std::filesystem::create_directories(path("none"));
  write_text("none/notes.txt", "x");
  expect_input_error([&] { import_point_folder(path("none")); }, "none", "no .ply or .xyz");
}

}  // namespace
}  // namespace arapd::geometry
