// Tests of the dataset folder (shape_collection.h): write/read round trips of mesh and point
// collections, seeded splits, extra files, overwrite rules, no partial output after a failed
// write, and an InputError naming the file and field for every inconsistent folder.
#include "geometry/collection/shape_collection.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <random>
#include <set>
#include <string>

#include "geometry/core/error.h"
#include "geometry/io/npy.h"
#include "geometry/mesh/icosphere.h"
#include "geometry/temp_folder_test.h"

namespace arapd::geometry {
namespace {

namespace fs = std::filesystem;

ShapeCollection mesh_collection(std::int64_t S = 6) {
  ShapeCollection c;
  c.manifest.name = "spheres";
  c.manifest.kind = CollectionKind::kMesh;
  c.manifest.units = "m";
  c.manifest.family = "test";
  c.manifest.source = "icosphere(1), randomly scaled";
  c.manifest.parameter_names = {"sx", "sy"};
  c.manifest.attributes["skeleton"] = "skeleton.json";
  c.template_mesh = icosphere(2);
  const auto n = c.template_mesh.V.rows();
  c.shapes = ShapeStack(S, n);
  c.params.resize(S, 2);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<float> u(0.5f, 2.0f);
  for (std::int64_t s = 0; s < S; ++s) {
    const float sx = u(rng), sy = u(rng);
    c.params(s, 0) = sx;
    c.params(s, 1) = sy;
    c.shapes.shape(s) = c.template_mesh.V.cast<float>();
    c.shapes.shape(s).col(0) *= sx;
    c.shapes.shape(s).col(1) *= sy;
    c.manifest.shape_names.push_back("shape_" + std::to_string(s));
  }
  c.split = make_split(S, 0.34, 11);
  return c;
}

ShapeCollection point_collection() {
  ShapeCollection c;
  c.manifest.name = "clouds";
  c.manifest.kind = CollectionKind::kPoints;
  c.manifest.units = "as in source";
  c.manifest.family = "imported";
  c.shapes = ShapeStack(3, 10);
  c.normals = ShapeStack(3, 10);
  for (std::size_t k = 0; k < c.shapes.data.size(); ++k) {
    c.shapes.data[k] = std::sin(0.1f * static_cast<float>(k));
    c.normals.data[k] = (k % 3 == 2) ? 1.0f : 0.0f;
  }
  c.split = make_split(3, 0.0, 0);
  return c;
}

class ShapeCollectionFolder : public testing::TempFolderTest {
 protected:
  std::size_t entries() const { return files_in_dir(); }
  // Replaces the first occurrence of from in file name (which must contain it).
  void edit(const std::string& name, const std::string& from, const std::string& to) const {
    std::string text = read_text(name);
    const auto at = text.find(from);
    ASSERT_NE(at, std::string::npos) << from << " not in " << name << ":\n" << text;
    text.replace(at, from.size(), to);
    write_text(name, text);
  }
};

void expect_same(const ShapeCollection& a, const ShapeCollection& b) {
  EXPECT_EQ(a.manifest.name, b.manifest.name);
  EXPECT_EQ(a.manifest.kind, b.manifest.kind);
  EXPECT_EQ(a.manifest.units, b.manifest.units);
  EXPECT_EQ(a.manifest.family, b.manifest.family);
  EXPECT_EQ(a.manifest.source, b.manifest.source);
  EXPECT_EQ(a.manifest.parameter_names, b.manifest.parameter_names);
  EXPECT_EQ(a.manifest.shape_names, b.manifest.shape_names);
  EXPECT_EQ(a.manifest.attributes, b.manifest.attributes);
  EXPECT_EQ(a.manifest.normalization.applied, b.manifest.normalization.applied);
  EXPECT_EQ(a.manifest.normalization.scale, b.manifest.normalization.scale);
  EXPECT_EQ(a.template_mesh.F, b.template_mesh.F);
  if (a.template_mesh.V.size() > 0) {
    // template.ply stores float32
    EXPECT_LT((a.template_mesh.V - b.template_mesh.V).cwiseAbs().maxCoeff(), 1e-6);
  }
  EXPECT_EQ(a.shapes.num_shapes, b.shapes.num_shapes);
  EXPECT_EQ(a.shapes.num_points, b.shapes.num_points);
  EXPECT_EQ(a.shapes.data, b.shapes.data) << "vertices are float32 on both sides: exact";
  EXPECT_EQ(a.normals.data, b.normals.data);
  EXPECT_EQ(a.params, b.params);
  EXPECT_EQ(a.split.train, b.split.train);
  EXPECT_EQ(a.split.test, b.split.test);
  EXPECT_EQ(a.split.seed, b.split.seed);
  EXPECT_EQ(a.split.test_fraction, b.split.test_fraction);
}

TEST(MakeSplit, IsSeededDisjointAndCovering) {
  const Split a = make_split(100, 0.2, 7);
  EXPECT_EQ(a.test.size(), 20u);
  EXPECT_EQ(a.train.size(), 80u);
  std::set<std::int64_t> all(a.train.begin(), a.train.end());
  all.insert(a.test.begin(), a.test.end());
  EXPECT_EQ(all.size(), 100u);
  EXPECT_TRUE(std::is_sorted(a.test.begin(), a.test.end()));
  EXPECT_EQ(make_split(100, 0.2, 7).test, a.test) << "same seed, same split";
  EXPECT_NE(make_split(100, 0.2, 8).test, a.test);
  EXPECT_EQ(a.seed, 7u);
  EXPECT_EQ(make_split(1, 0.5, 0).test.size(), 0u) << "training is never empty";
  EXPECT_EQ(make_split(3, 0.9, 0).test.size(), 2u);
  EXPECT_EQ(make_split(10, 0.0, 0).train.size(), 10u);
  EXPECT_THROW(make_split(10, 1.0, 0), InputError);
  EXPECT_THROW(make_split(10, -0.1, 0), InputError);
  EXPECT_THROW(make_split(10, std::nan(""), 0), InputError);
}

TEST_F(ShapeCollectionFolder, MeshRoundTripWithExtraFiles) {
  const ShapeCollection c = mesh_collection();
  WriteShapeCollectionOptions options;
  options.write_extra_files = [](const std::string& tmp) {
    std::ofstream(fs::path(tmp) / "skeleton.json") << "{\"joints\": []}\n";
    fs::create_directory(fs::path(tmp) / "extras");
  };
  write_shape_collection(path("data"), c, options);
  for (const char* f : {"manifest.json", "template.ply", "vertices.npy", "params.npy", "split.json",
                        "skeleton.json"}) {
    EXPECT_TRUE(fs::exists(dir_ / "data" / f)) << f;
  }
  EXPECT_FALSE(fs::exists(dir_ / "data" / "normals.npy"));
  EXPECT_EQ(entries(), 1u) << "no temporary folder left beside the output";
  const ShapeCollection r = read_shape_collection(path("data"));
  expect_same(c, r);
  EXPECT_EQ(r.extra_files, (std::vector<std::string>{"extras", "skeleton.json"}));
  const std::string manifest = read_text("data/manifest.json");
  for (const char* key : {"\"format_version\": 1", "\"kind\": \"mesh\"", "\"units\": \"m\"",
                          "\"family\": \"test\"", "\"parameter_names\"", "\"counts\"",
                          "\"shapes\": 6", "\"vertices\": 42", "\"source\"", "\"split\""}) {
    EXPECT_NE(manifest.find(key), std::string::npos) << key << " in\n" << manifest;
  }
}

TEST_F(ShapeCollectionFolder, PointRoundTrip) {
  const ShapeCollection c = point_collection();
  write_shape_collection(path("pts"), c);
  EXPECT_TRUE(fs::exists(dir_ / "pts" / "points.npy"));
  EXPECT_TRUE(fs::exists(dir_ / "pts" / "normals.npy"));
  EXPECT_FALSE(fs::exists(dir_ / "pts" / "template.ply"));
  expect_same(c, read_shape_collection(path("pts")));
}

TEST_F(ShapeCollectionFolder, NumpyReadsTheFolder) {
  if (std::system("/usr/bin/python3 -c 'import numpy' >/dev/null 2>&1") != 0) {
    GTEST_SKIP() << "/usr/bin/python3 with numpy not found; skipping";
  }
  write_shape_collection(path("data"), mesh_collection());
  const std::string cmd = "cd '" + path("data") +
                          "' && /usr/bin/python3 -c \"import numpy as np, json; "
                          "m = json.load(open('manifest.json')); "
                          "v = np.load('vertices.npy'); p = np.load('params.npy'); "
                          "s = json.load(open('split.json')); "
                          "assert v.shape == (m['counts']['shapes'], m['counts']['vertices'], 3); "
                          "assert v.dtype == np.float32 and p.shape == (6, 2); "
                          "assert len(s['train']) + len(s['test']) == 6\"";
  EXPECT_EQ(std::system(cmd.c_str()), 0);
}

TEST_F(ShapeCollectionFolder, OverwriteRules) {
  const ShapeCollection c = mesh_collection();
  fs::create_directory(dir_ / "empty");
  write_shape_collection(path("empty"), c);  // an empty folder is fine
  EXPECT_TRUE(fs::exists(dir_ / "empty" / "vertices.npy"));

  std::ofstream(dir_ / "empty" / "old.txt") << "old";
  expect_input_error([&] { write_shape_collection(path("empty"), c); }, "not empty", "overwrite");
  EXPECT_TRUE(fs::exists(dir_ / "empty" / "old.txt")) << "nothing changed";

  ShapeCollection d = mesh_collection(4);
  d.manifest.name = "second";
  WriteShapeCollectionOptions options;
  options.overwrite = true;
  write_shape_collection(path("empty"), d, options);
  EXPECT_FALSE(fs::exists(dir_ / "empty" / "old.txt")) << "replaced as a whole";
  expect_same(d, read_shape_collection(path("empty")));
  EXPECT_EQ(entries(), 1u);

  write_text("file", "x");
  expect_input_error([&] { write_shape_collection(path("file"), c, options); }, "not a folder");
  expect_input_error([&] { write_shape_collection((dir_ / "no/such/parent").string(), c); },
                     "parent");
}

TEST_F(ShapeCollectionFolder, FailedWriteLeavesNoPartialOutput) {
  ShapeCollection c = mesh_collection();
  c.shapes.shape(3)(5, 1) = std::numeric_limits<float>::quiet_NaN();
  expect_input_error([&] { write_shape_collection(path("data"), c); }, "vertices.npy",
                     "shape 3 (point 5)");
  EXPECT_EQ(entries(), 0u) << "neither the folder nor a temporary one";

  // A failure after the files are written (the extra-file callback throws): the temporary
  // folder is removed and an existing folder keeps its contents.
  const ShapeCollection good = mesh_collection();
  write_shape_collection(path("data"), good);
  WriteShapeCollectionOptions options;
  options.overwrite = true;
  options.write_extra_files = [](const std::string&) {
    throw InputError("skeleton missing");
  };
  ShapeCollection other = mesh_collection(3);
  other.manifest.name = "other";
  EXPECT_THROW(write_shape_collection(path("data"), other, options), InputError);
  EXPECT_EQ(entries(), 1u);
  EXPECT_EQ(read_shape_collection(path("data")).manifest.name, "spheres");
}

TEST_F(ShapeCollectionFolder, ValidationNamesTheProblem) {
  {
    ShapeCollection c = point_collection();
    c.normals.data[7] = std::numeric_limits<float>::infinity();
    expect_input_error([&] { validate_shape_collection(c); }, "normals.npy", "shape 0 (point 2)");
  }
  {
    ShapeCollection c = mesh_collection();
    c.split.test.push_back(99);
    expect_input_error([&] { validate_shape_collection(c); }, "split.json", "99");
  }
  {
    ShapeCollection c = mesh_collection();
    c.split.test.push_back(c.split.train[0]);
    expect_input_error([&] { validate_shape_collection(c); }, "both 'train' and 'test'");
  }
  {
    ShapeCollection c = mesh_collection();
    c.params.resize(6, 3);
    c.params.setZero();
    expect_input_error([&] { validate_shape_collection(c); }, "params.npy", "(6, 2)");
  }
  {
    ShapeCollection c = mesh_collection();
    c.template_mesh.F(4, 1) = 1000;
    expect_input_error([&] { validate_shape_collection(c); }, "template.ply", "face 4");
  }
  {
    // A zero-area template face: import, validate and training all refuse it (one validation,
    // validate_mesh, issue 22 item 5), instead of import accepting what validate rejects.
    ShapeCollection c = mesh_collection();
    const Index a = c.template_mesh.F(2, 0), b = c.template_mesh.F(2, 1);
    c.template_mesh.V.row(c.template_mesh.F(2, 2)) =
        0.5 * (c.template_mesh.V.row(a) + c.template_mesh.V.row(b));
    expect_input_error([&] { validate_shape_collection(c); }, "template.ply", "degenerate");
    expect_input_error([&] { write_shape_collection((dir_ / "zero-area").string(), c); },
                       "degenerate");
    EXPECT_FALSE(fs::exists(dir_ / "zero-area"));
  }
  {
    ShapeCollection c = mesh_collection();
    c.manifest.units.clear();
    expect_input_error([&] { validate_shape_collection(c); }, "'units'");
  }
  {
    ShapeCollection c = mesh_collection();
    c.manifest.shape_names.pop_back();
    expect_input_error([&] { validate_shape_collection(c); }, "shape_names");
  }
}

TEST_F(ShapeCollectionFolder, ReadRejectsInconsistentFolders) {
  const ShapeCollection c = mesh_collection();
  auto fresh = [&] {
    fs::remove_all(dir_ / "d");
    write_shape_collection(path("d"), c);
  };
  const auto read = [&] {
    read_shape_collection(path("d"));
  };

  fresh();
  fs::remove(dir_ / "d" / "vertices.npy");
  expect_input_error(read, "vertices.npy", "does not exist");

  fresh();
  fs::remove(dir_ / "d" / "template.ply");
  expect_input_error(read, "template.ply", "does not exist");

  fresh();
  fs::remove(dir_ / "d" / "manifest.json");
  expect_input_error(read, "manifest.json", "does not exist");

  fresh();
  write_text("d/manifest.json", "");
  expect_input_error(read, "manifest.json", "empty");

  fresh();
  write_text("d/manifest.json", read_text("d/manifest.json").substr(0, 50));
  expect_input_error(read, "manifest.json", "not valid JSON");

  fresh();
  edit("d/manifest.json", "\"units\": \"m\",", "");
  expect_input_error(read, "manifest.json", "field 'units': missing");

  fresh();
  edit("d/manifest.json", "\"units\": \"m\"", "\"units\": 3");
  expect_input_error(read, "manifest.json", "field 'units': expected a string");

  fresh();
  edit("d/manifest.json", "\"kind\": \"mesh\"", "\"kind\": \"cloud\"");
  expect_input_error(read, "manifest.json", "field 'kind'");

  fresh();
  edit("d/manifest.json", "\"shapes\": 6", "\"shapes\": 7");
  expect_input_error(read, "counts.shapes", "vertices.npy");

  fresh();
  edit("d/split.json", "\"test\": [", "\"test\": [17,");
  expect_input_error(read, "split.json", "index 17 is out of range");

  fresh();
  edit("d/split.json", "\"seed\"", "\"seeed\"");
  expect_input_error(read, "split.json", "field 'seed': missing");

  fresh();
  fs::remove(dir_ / "d" / "split.json");
  expect_input_error(read, "split.json", "does not exist");

  fresh();
  {
    const std::string v = read_text("d/vertices.npy");
    write_text("d/vertices.npy", v.substr(0, v.size() - 10));
  }
  expect_input_error(read, "vertices.npy", "truncated");

  fresh();
  write_text("d/vertices.npy", "");
  expect_input_error(read, "vertices.npy", "empty");

  fresh();
  {
    ShapeStack wrong(6, 41);
    write_npy_shape_stack(path("d/vertices.npy"), wrong);
  }
  expect_input_error(read, "counts.vertices", "41");

  fresh();
  {
    ShapeStack nan = c.shapes;
    nan.shape(4)(0, 2) = std::numeric_limits<float>::quiet_NaN();
    write_npy_shape_stack(path("d/vertices.npy"), nan);
  }
  expect_input_error(read, "vertices.npy", "shape 4 (point 0) has a non-finite coordinate");

  fresh();
  {
    const std::vector<double> v(6 * 42 * 3, 0.0);
    write_npy(path("d/vertices.npy"), make_npy_array<double>({6, 42, 3}, v.data()));
  }
  expect_input_error(read, "vertices.npy", "expected float32");

  fresh();
  {
    const std::vector<float> p(6 * 3, 0.0f);
    write_npy(path("d/params.npy"), make_npy_array<float>({6, 3}, p.data()));
  }
  expect_input_error(read, "params.npy", "(6, 2)");

  fresh();
  fs::remove(dir_ / "d" / "params.npy");
  expect_input_error(read, "params.npy", "does not exist");

  expect_input_error([&] { read_shape_collection(path("nowhere")); }, "nowhere", "not a folder");
}

}  // namespace
}  // namespace arapd::geometry
