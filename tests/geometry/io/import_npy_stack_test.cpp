// Tests of import_npy_stack: an (S, n, 3) stack (float32 or float64) plus a template mesh, and
// clear errors for a mismatched template, a wrong shape and NaN coordinates.
#include "geometry/io/import_npy_stack.h"

#include <gtest/gtest.h>

#include <limits>
#include <vector>

#include "geometry/io/npy.h"
#include "geometry/io/write_mesh.h"
#include "geometry/mesh/icosphere.h"
#include "geometry/temp_folder_test.h"

namespace arapd::geometry {
namespace {

class ImportNpyStack : public testing::TempFolderTest {
 protected:
  // S shapes of the icosphere(2), shape s scaled by 1 + 0.1 s, as float64.
  std::vector<double> stack(int S) const {
    const TriMesh m = icosphere(2);
    std::vector<double> v;
    for (int s = 0; s < S; ++s) {
      for (Eigen::Index i = 0; i < m.V.rows(); ++i) {
        for (int k = 0; k < 3; ++k) v.push_back(m.V(i, k) * (1.0 + 0.1 * s));
      }
    }
    return v;
  }
};

TEST_F(ImportNpyStack, ReadsStackAndTemplate) {
  write_mesh(path("template.off"), icosphere(2));
  const std::vector<double> v = stack(5);
  write_npy(path("shapes.npy"), make_npy_array<double>({5, 42, 3}, v.data()));
  const ShapeCollection c = import_npy_stack(path("shapes.npy"), path("template.off"));
  ASSERT_EQ(c.shapes.num_shapes, 5);
  ASSERT_EQ(c.shapes.num_points, 42);
  EXPECT_EQ(c.manifest.name, "shapes");
  EXPECT_EQ(c.template_mesh.F, icosphere(2).F);
  for (std::size_t k = 0; k < v.size(); ++k) ASSERT_EQ(c.shapes.data[k], static_cast<float>(v[k]));

  write_shape_collection(path("out"), c);
  const ShapeCollection r = read_shape_collection(path("out"));
  EXPECT_EQ(r.shapes.data, c.shapes.data);
  EXPECT_EQ(r.template_mesh.F, c.template_mesh.F);
}

TEST_F(ImportNpyStack, RejectsBadInput) {
  write_mesh(path("template.obj"), icosphere(2));
  write_mesh(path("small.obj"), icosphere(1));
  std::vector<double> v = stack(3);
  write_npy(path("ok.npy"), make_npy_array<double>({3, 42, 3}, v.data()));
  expect_input_error([&] { import_npy_stack(path("ok.npy"), path("small.obj")); }, "small.obj",
                     "12");
  expect_input_error([&] { import_npy_stack(path("ok.npy"), path("absent.obj")); }, "absent.obj");

  write_npy(path("flat.npy"), make_npy_array<double>({3, 126}, v.data()));
  expect_input_error([&] { import_npy_stack(path("flat.npy"), path("template.obj")); }, "flat.npy",
                     "(S, n, 3)");

  write_npy(path("none.npy"), make_npy_array<float>({0, 42, 3}, nullptr));
  expect_input_error([&] { import_npy_stack(path("none.npy"), path("template.obj")); }, "none.npy",
                     "at least one shape");

  v[3 * (42 * 2 + 5) + 1] = std::numeric_limits<double>::quiet_NaN();
  write_npy(path("nan.npy"), make_npy_array<double>({3, 42, 3}, v.data()));
  expect_input_error([&] { import_npy_stack(path("nan.npy"), path("template.obj")); }, "nan.npy",
                     "shape 2 (vertex 5)");

  write_text("empty.npy", "");
  expect_input_error([&] { import_npy_stack(path("empty.npy"), path("template.obj")); },
                     "empty.npy", "empty");
}

}  // namespace
}  // namespace arapd::geometry
