// Tests of import_md2 on the MD2 models of Debian's assimp-testmodels (skipped with a message
// when absent): one shape per frame, one shared connectivity from corners welded across all
// frames, a valid template; and InputErrors for empty, truncated and non-MD2 files.
#include "geometry/io/import_md2.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <vector>

#include "geometry/mesh/validate_mesh.h"
#include "geometry/temp_folder_test.h"

namespace arapd::geometry {
namespace {

const char kSydney[] = "/usr/share/assimp/models/MD2/sydney.md2";
const char kFaerie[] = "/usr/share/assimp/models/MD2/faerie.md2";

class ImportMd2 : public testing::TempFolderTest {};

// Every vertex is distinct in at least one frame (welding is complete) and every shape uses
// the template's connectivity (there is only one F).
void expect_fully_welded(const ShapeCollection& c) {
  std::map<std::vector<float>, std::int64_t> seen;
  for (std::int64_t v = 0; v < c.shapes.num_points; ++v) {
    std::vector<float> tuple;
    for (std::int64_t s = 0; s < c.shapes.num_shapes; ++s) {
      for (int k = 0; k < 3; ++k) tuple.push_back(c.shapes.shape(s)(v, k));
    }
    const auto [it, inserted] = seen.emplace(tuple, v);
    EXPECT_TRUE(inserted) << "vertices " << it->second << " and " << v
                          << " coincide in every frame but were not welded";
  }
}

TEST_F(ImportMd2, SydneyGives198ShapesWithOneConnectivity) {
  if (!std::filesystem::exists(kSydney)) {
    GTEST_SKIP() << kSydney << " not found (Debian package assimp-testmodels); skipping";
  }
  if (!import_md2_available()) GTEST_SKIP() << "built without assimp (ARAPD_WITH_ASSIMP=OFF)";
  const ShapeCollection c = import_md2(kSydney);
  EXPECT_EQ(c.shapes.num_shapes, 198);
  EXPECT_EQ(c.manifest.name, "sydney");
  EXPECT_EQ(c.manifest.shape_names.size(), 198u);
  EXPECT_EQ(c.manifest.attributes.at("md2_frames"), "198");
  const std::int64_t corners = std::stoll(c.manifest.attributes.at("md2_corners"));
  EXPECT_LT(c.shapes.num_points, corners / 3) << "welding shares vertices between triangles";
  EXPECT_EQ(c.template_mesh.V.rows(), c.shapes.num_points);
  EXPECT_GT(c.template_mesh.F.rows(), 0);
  const MeshReport report = validate_mesh(c.template_mesh);
  EXPECT_TRUE(report.ok()) << report.summary();
  expect_fully_welded(c);
  // Animated: the frames differ.
  EXPECT_GT((c.shapes.shape(0) - c.shapes.shape(100)).cwiseAbs().maxCoeff(), 1e-3);

  write_shape_collection(path("sydney"), c);
  const ShapeCollection r = read_shape_collection(path("sydney"));
  EXPECT_EQ(r.shapes.num_shapes, 198);
  EXPECT_EQ(r.template_mesh.F, c.template_mesh.F);
  EXPECT_EQ(r.shapes.data, c.shapes.data);
}

TEST_F(ImportMd2, FaerieAlsoWelds) {
  if (!std::filesystem::exists(kFaerie)) {
    GTEST_SKIP() << kFaerie << " not found (Debian package assimp-testmodels); skipping";
  }
  if (!import_md2_available()) GTEST_SKIP() << "built without assimp (ARAPD_WITH_ASSIMP=OFF)";
  const ShapeCollection c = import_md2(kFaerie);
  EXPECT_GT(c.shapes.num_shapes, 1);
  EXPECT_TRUE(validate_mesh(c.template_mesh).ok()) << validate_mesh(c.template_mesh).summary();
  expect_fully_welded(c);
}

TEST_F(ImportMd2, RejectsBadFiles) {
  write_text("empty.md2", "");
  expect_input_error([&] { import_md2(path("empty.md2")); }, "empty.md2", "empty");
  write_text("text.md2", "this is not a model, but it is long enough to hold a header..........");
  expect_input_error([&] { import_md2(path("text.md2")); }, "text.md2", "IDP2");
  write_text("short.md2", "IDP2\x08");
  expect_input_error([&] { import_md2(path("short.md2")); }, "short.md2", "truncated");
  expect_input_error([&] { import_md2(path("absent.md2")); }, "absent.md2", "does not exist");
  if (std::filesystem::exists(kSydney)) {
    std::ifstream in(kSydney, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    write_text("cut.md2", bytes.substr(0, bytes.size() / 2));
    expect_input_error([&] { import_md2(path("cut.md2")); }, "cut.md2", "truncated");
  }
}

}  // namespace
}  // namespace arapd::geometry
