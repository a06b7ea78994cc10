#include "geometry/collection/shape_collection.h"

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <set>
#include <system_error>

#include <fcntl.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include "geometry/core/error.h"
#include "geometry/core/file_util.h"
#include "geometry/io/npy.h"
#include "geometry/io/read_mesh.h"
#include "geometry/io/write_mesh.h"
#include "geometry/mesh/validate_mesh.h"

namespace arapd::geometry {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr char kManifest[] = "manifest.json";
constexpr char kTemplate[] = "template.ply";
constexpr char kVertices[] = "vertices.npy";
constexpr char kPoints[] = "points.npy";
constexpr char kNormals[] = "normals.npy";
constexpr char kParams[] = "params.npy";
constexpr char kSplit[] = "split.json";

const char* shapes_file(CollectionKind kind) {
  return kind == CollectionKind::kMesh ? kVertices : kPoints;
}
const char* kind_name(CollectionKind kind) {
  return kind == CollectionKind::kMesh ? "mesh" : "points";
}
const char* axis_name(int axis) {
  return axis == 0 ? "x" : axis == 1 ? "y" : "z";
}

// Uniform integer in [0, bound) from the raw 64-bit output of a std::mt19937_64 (whose sequence
// the standard fixes), by rejection, so splits do not depend on the library's distributions.
std::uint64_t uniform_below(std::mt19937_64& rng, std::uint64_t bound) {
  const std::uint64_t limit =
      std::numeric_limits<std::uint64_t>::max() - std::numeric_limits<std::uint64_t>::max() % bound;
  std::uint64_t r = 0;
  do {
    r = rng();
  } while (r >= limit);
  return r % bound;
}

// The first non-finite value of a stack, as "shape s point i".
void require_finite(const ShapeStack& stack, const std::string& where, const std::string& what) {
  const std::int64_t n = stack.num_points;
  for (std::size_t k = 0; k < stack.data.size(); ++k) {
    if (!std::isfinite(stack.data[k])) {
      const std::int64_t point = static_cast<std::int64_t>(k / 3);
      throw InputError(where + " shape " + std::to_string(point / n) + " (point " +
                       std::to_string(point % n) + ") has a non-finite " + what);
    }
  }
}

void require_split(const Split& split, std::int64_t num_shapes, const std::string& where) {
  std::vector<char> seen(static_cast<std::size_t>(num_shapes), 0);
  for (const auto* list : {&split.train, &split.test}) {
    const char* name = list == &split.train ? "train" : "test";
    for (const std::int64_t i : *list) {
      if (i < 0 || i >= num_shapes) {
        throw InputError(where + " field '" + name + "': index " + std::to_string(i) +
                         " is out of range, expected 0 <= index < " + std::to_string(num_shapes) +
                         " (the number of shapes)");
      }
      if (seen[i] != 0) {
        throw InputError(where + " field '" + name + "': index " + std::to_string(i) +
                         (seen[i] == 1 && list == &split.test ? " is in both 'train' and 'test'"
                                                              : " appears twice"));
      }
      seen[i] = list == &split.train ? 1 : 2;
    }
  }
  if (!(split.test_fraction >= 0.0 && split.test_fraction < 1.0)) {
    throw InputError(where + " field 'test_fraction': " + std::to_string(split.test_fraction) +
                     " is outside [0, 1)");
  }
}

// ---- JSON ------------------------------------------------------------------------------------

// ordered_json keeps the keys in the order written, for people reading the file.
nlohmann::ordered_json manifest_to_json(const ShapeCollection& c) {
  const CollectionManifest& m = c.manifest;
  nlohmann::ordered_json j;
  j["format_version"] = kShapeCollectionFormatVersion;
  j["name"] = m.name;
  j["kind"] = kind_name(m.kind);
  j["units"] = m.units;
  j["family"] = m.family;
  j["source"] = m.source;
  j["parameter_names"] = m.parameter_names;
  nlohmann::ordered_json counts;
  counts["shapes"] = c.shapes.num_shapes;
  if (m.kind == CollectionKind::kMesh) {
    counts["vertices"] = c.shapes.num_points;
    counts["faces"] = static_cast<std::int64_t>(c.template_mesh.F.rows());
  } else {
    counts["points"] = c.shapes.num_points;
  }
  counts["train"] = c.split.train.size();
  counts["test"] = c.split.test.size();
  j["counts"] = counts;
  nlohmann::ordered_json files;
  if (m.kind == CollectionKind::kMesh) files["template"] = kTemplate;
  files[m.kind == CollectionKind::kMesh ? "vertices" : "points"] = shapes_file(m.kind);
  if (!c.normals.empty()) files["normals"] = kNormals;
  if (c.params.size() > 0) files["params"] = kParams;
  files["split"] = kSplit;
  j["files"] = files;
  nlohmann::ordered_json norm;
  norm["applied"] = m.normalization.applied;
  norm["scale"] = m.normalization.scale;
  norm["up_axis"] = axis_name(m.normalization.up_axis);
  norm["target_height"] = m.normalization.target_height;
  norm["source_units"] = m.normalization.source_units;
  j["normalization"] = norm;
  if (!m.shape_names.empty()) j["shape_names"] = m.shape_names;
  if (!m.attributes.empty()) j["attributes"] = m.attributes;
  return j;
}

nlohmann::ordered_json split_to_json(const Split& s) {
  nlohmann::ordered_json j;
  j["train"] = s.train;
  j["test"] = s.test;
  j["seed"] = s.seed;
  j["test_fraction"] = s.test_fraction;
  return j;
}

// Typed access to JSON fields with errors naming the file and the field.
class JsonReader {
 public:
  JsonReader(std::string file) : file_(std::move(file)) {}

  [[noreturn]] void fail(const std::string& field, const std::string& message) const {
    throw InputError("read_shape_collection: '" + file_ + "' field '" + field + "': " + message);
  }
  const json& field(const json& j, const std::string& key, const std::string& path) const {
    if (!j.contains(key)) fail(path, "missing");
    return j.at(key);
  }
  std::string string(const json& j, const std::string& key, const std::string& path) const {
    const json& v = field(j, key, path);
    if (!v.is_string()) fail(path, std::string("expected a string, found ") + v.type_name());
    return v.get<std::string>();
  }
  std::int64_t integer(const json& j, const std::string& key, const std::string& path) const {
    const json& v = field(j, key, path);
    if (!v.is_number_integer())
      fail(path, std::string("expected an integer, found ") + v.type_name());
    return v.get<std::int64_t>();
  }
  double number(const json& j, const std::string& key, const std::string& path) const {
    const json& v = field(j, key, path);
    if (!v.is_number()) fail(path, std::string("expected a number, found ") + v.type_name());
    return v.get<double>();
  }
  bool boolean(const json& j, const std::string& key, const std::string& path) const {
    const json& v = field(j, key, path);
    if (!v.is_boolean()) fail(path, std::string("expected true or false, found ") + v.type_name());
    return v.get<bool>();
  }
  std::vector<std::string> strings(const json& j, const std::string& key,
                                   const std::string& path) const {
    const json& v = field(j, key, path);
    if (!v.is_array())
      fail(path, std::string("expected a list of strings, found ") + v.type_name());
    std::vector<std::string> out;
    for (std::size_t i = 0; i < v.size(); ++i) {
      if (!v[i].is_string()) {
        fail(path + "[" + std::to_string(i) + "]",
             std::string("expected a string, found ") + v[i].type_name());
      }
      out.push_back(v[i].get<std::string>());
    }
    return out;
  }
  std::vector<std::int64_t> indices(const json& j, const std::string& key,
                                    const std::string& path) const {
    const json& v = field(j, key, path);
    if (!v.is_array())
      fail(path, std::string("expected a list of indices, found ") + v.type_name());
    std::vector<std::int64_t> out;
    out.reserve(v.size());
    for (std::size_t i = 0; i < v.size(); ++i) {
      if (!v[i].is_number_integer()) {
        fail(path + "[" + std::to_string(i) + "]",
             std::string("expected an integer index, found ") + v[i].type_name());
      }
      out.push_back(v[i].get<std::int64_t>());
    }
    return out;
  }
  const json& object(const json& j, const std::string& key, const std::string& path) const {
    const json& v = field(j, key, path);
    if (!v.is_object()) fail(path, std::string("expected an object, found ") + v.type_name());
    return v;
  }

 private:
  std::string file_;
};

json parse_json_file(const std::string& path) {
  detail::require_nonempty_file("read_shape_collection", path);
  std::ifstream in(path);
  if (!in) throw InputError("read_shape_collection: cannot open '" + path + "'");
  try {
    return json::parse(in);
  } catch (const json::exception& e) {
    throw InputError("read_shape_collection: '" + path + "' is not valid JSON: " + e.what());
  }
}

void write_text_file(const std::string& path, const std::string& text) {
  write_file_atomically(path, text);
}

// An (S, n, 3) float32 array of a dataset folder (no silent conversion from other dtypes: the
// folder format fixes float32).
ShapeStack read_float32_stack(const std::string& path) {
  NpyArray a = read_npy(path);
  if (a.dtype != NpyDtype::kFloat32 || a.shape.size() != 3 || a.shape[2] != 3) {
    std::string shape;
    for (const std::int64_t d : a.shape) shape += (shape.empty() ? "" : ", ") + std::to_string(d);
    throw InputError("read_shape_collection: '" + path + "' holds " + npy_dtype_descr(a.dtype) +
                     " of shape (" + shape + "), expected float32 ('<f4') of shape (S, n, 3)");
  }
  ShapeStack stack;
  stack.num_shapes = a.shape[0];
  stack.num_points = a.shape[1];
  stack.data.resize(a.bytes.size() / sizeof(float));
  if (!a.bytes.empty()) std::memcpy(stack.data.data(), a.bytes.data(), a.bytes.size());
  return stack;
}

// ---- folder replacement ----------------------------------------------------------------------

bool is_empty_dir(const fs::path& p) {
  return fs::is_directory(p) && fs::is_empty(p);
}

// Moves the finished folder tmp to dir. An existing empty dir is replaced by rename(2); a
// non-empty one (overwrite) is exchanged with tmp by renameat2(RENAME_EXCHANGE) where the file
// system supports it, else moved aside, and the old contents are removed afterwards.
void move_into_place(const fs::path& tmp, const fs::path& dir, bool overwrite) {
  std::error_code ec;
  if (!fs::exists(dir) || is_empty_dir(dir)) {
    fs::rename(tmp, dir, ec);
    if (ec) {
      throw std::runtime_error("write_shape_collection: cannot rename '" + tmp.string() + "' to '" +
                               dir.string() + "': " + ec.message());
    }
    return;
  }
  if (!overwrite) {
    throw InputError("write_shape_collection: '" + dir.string() +
                     "' appeared and is not empty; not overwriting");
  }
#ifdef RENAME_EXCHANGE
  if (::renameat2(AT_FDCWD, tmp.c_str(), AT_FDCWD, dir.c_str(), RENAME_EXCHANGE) == 0) {
    fs::remove_all(tmp, ec);  // now the old folder
    return;
  }
#endif
  const fs::path old = tmp.string() + ".old";
  fs::rename(dir, old, ec);
  if (ec) {
    throw std::runtime_error("write_shape_collection: cannot move the old '" + dir.string() +
                             "' aside: " + ec.message());
  }
  fs::rename(tmp, dir, ec);
  if (ec) {
    std::error_code restore;
    fs::rename(old, dir, restore);
    throw std::runtime_error("write_shape_collection: cannot rename '" + tmp.string() + "' to '" +
                             dir.string() + "': " + ec.message());
  }
  fs::remove_all(old, ec);
}

}  // namespace

Split make_split(std::int64_t num_shapes, double test_fraction, std::uint64_t seed) {
  if (num_shapes < 0) throw InputError("make_split: negative number of shapes");
  if (!(test_fraction >= 0.0 && test_fraction < 1.0)) {
    throw InputError("make_split: test_fraction " + std::to_string(test_fraction) +
                     " is outside [0, 1)");
  }
  std::int64_t num_test = static_cast<std::int64_t>(std::llround(test_fraction * num_shapes));
  if (num_shapes > 0) num_test = std::min(num_test, num_shapes - 1);
  std::vector<std::int64_t> order(static_cast<std::size_t>(num_shapes));
  for (std::int64_t i = 0; i < num_shapes; ++i) order[i] = i;
  std::mt19937_64 rng(seed);
  for (std::int64_t i = num_shapes - 1; i > 0; --i) {
    const auto j = static_cast<std::int64_t>(uniform_below(rng, static_cast<std::uint64_t>(i + 1)));
    std::swap(order[i], order[j]);
  }
  Split split;
  split.seed = seed;
  split.test_fraction = test_fraction;
  split.test.assign(order.begin(), order.begin() + num_test);
  split.train.assign(order.begin() + num_test, order.end());
  std::sort(split.test.begin(), split.test.end());
  std::sort(split.train.begin(), split.train.end());
  return split;
}

void validate_shape_collection(const ShapeCollection& c, const std::string& context) {
  const CollectionManifest& m = c.manifest;
  const std::string ctx = context + ": ";
  if (m.name.empty()) throw InputError(ctx + "manifest field 'name' is empty");
  if (m.units.empty()) throw InputError(ctx + "manifest field 'units' is empty");
  if (m.family.empty()) throw InputError(ctx + "manifest field 'family' is empty");
  if (m.normalization.up_axis < 0 || m.normalization.up_axis > 2) {
    throw InputError(ctx + "manifest field 'normalization.up_axis' must be 0, 1 or 2");
  }
  if (!(std::isfinite(m.normalization.scale) && m.normalization.scale > 0)) {
    throw InputError(ctx + "manifest field 'normalization.scale' must be positive");
  }
  const std::string shapes = shapes_file(m.kind);
  const ShapeStack& s = c.shapes;
  const std::int64_t S = s.num_shapes;
  if (S <= 0) throw InputError(ctx + shapes + " holds no shapes (S = " + std::to_string(S) + ")");
  if (s.num_points <= 0) {
    throw InputError(ctx + shapes + " has " + std::to_string(s.num_points) +
                     " points per shape, expected at least 1");
  }
  if (s.data.size() != static_cast<std::size_t>(3 * S * s.num_points)) {
    throw InputError(ctx + shapes + " holds " + std::to_string(s.data.size()) +
                     " values, expected 3 * S * n = " + std::to_string(3 * S * s.num_points));
  }
  require_finite(s, ctx + shapes, "coordinate");

  if (m.kind == CollectionKind::kMesh) {
    const TriMesh& t = c.template_mesh;
    if (t.F.rows() == 0) throw InputError(ctx + kTemplate + " has no faces");
    if (t.V.rows() != s.num_points) {
      throw InputError(ctx + kTemplate + " has " + std::to_string(t.V.rows()) + " vertices but " +
                       shapes + " has shape (" + std::to_string(S) + ", " +
                       std::to_string(s.num_points) + ", 3); expected n to match the template");
    }
    if (!t.V.allFinite()) throw InputError(ctx + kTemplate + " has a non-finite vertex coordinate");
    for (Eigen::Index f = 0; f < t.F.rows(); ++f) {
      for (int k = 0; k < 3; ++k) {
        if (t.F(f, k) < 0 || t.F(f, k) >= t.V.rows()) {
          throw InputError(ctx + kTemplate + " face " + std::to_string(f) + " has vertex index " +
                           std::to_string(t.F(f, k)) + ", expected 0 <= index < " +
                           std::to_string(t.V.rows()));
        }
      }
    }
    if (!c.normals.empty()) {
      throw InputError(ctx + "normals are only stored for kind 'points' (" + kNormals +
                       "); mesh normals follow from template.ply");
    }
    // The one mesh validation (validate_mesh's defaults) for every path into and out of a
    // collection: import, arapd-data validate and training refuse the same templates (zero-area
    // or repeated-vertex faces, non-manifold edges).
    validate_mesh(t).throw_if_errors(ctx + kTemplate);
  } else {
    if (c.template_mesh.V.rows() != 0 || c.template_mesh.F.rows() != 0) {
      throw InputError(ctx + "kind 'points' has no template mesh; template_mesh must be empty");
    }
    if (!c.normals.empty()) {
      if (c.normals.num_shapes != S || c.normals.num_points != s.num_points ||
          c.normals.data.size() != s.data.size()) {
        throw InputError(ctx + kNormals + " has shape (" + std::to_string(c.normals.num_shapes) +
                         ", " + std::to_string(c.normals.num_points) + ", 3), expected (" +
                         std::to_string(S) + ", " + std::to_string(s.num_points) + ", 3) as " +
                         kPoints);
      }
      require_finite(c.normals, ctx + kNormals, "normal");
    }
  }

  const auto P = static_cast<Eigen::Index>(m.parameter_names.size());
  if (c.params.size() > 0 || P > 0) {
    if (c.params.rows() != S || c.params.cols() != P) {
      throw InputError(ctx + kParams + " has shape (" + std::to_string(c.params.rows()) + ", " +
                       std::to_string(c.params.cols()) + "), expected (" + std::to_string(S) +
                       ", " + std::to_string(P) + ") (S shapes by the " + std::to_string(P) +
                       " manifest parameter_names)");
    }
    for (Eigen::Index i = 0; i < c.params.rows(); ++i) {
      for (Eigen::Index k = 0; k < P; ++k) {
        if (!std::isfinite(c.params(i, k))) {
          throw InputError(ctx + kParams + " shape " + std::to_string(i) + " parameter '" +
                           m.parameter_names[k] + "' is not finite");
        }
      }
    }
  }
  if (!m.shape_names.empty() && static_cast<std::int64_t>(m.shape_names.size()) != S) {
    throw InputError(ctx + "manifest field 'shape_names' has " +
                     std::to_string(m.shape_names.size()) + " entries, expected " +
                     std::to_string(S) + " (one per shape)");
  }
  require_split(c.split, S, ctx + kSplit);
}

void write_shape_collection(const std::string& dir, const ShapeCollection& c,
                            const WriteShapeCollectionOptions& options) {
  validate_shape_collection(c, "write_shape_collection: '" + dir + "'");
  const fs::path target = fs::absolute(fs::path(dir)).lexically_normal();
  const fs::path leaf = target.filename().empty() ? target.parent_path() : target;
  std::error_code ec;
  if (fs::exists(leaf, ec)) {
    if (!fs::is_directory(leaf)) {
      throw InputError("write_shape_collection: '" + dir + "' exists and is not a folder");
    }
    if (!options.overwrite && !fs::is_empty(leaf)) {
      throw InputError("write_shape_collection: '" + dir +
                       "' exists and is not empty; set overwrite to replace it");
    }
  }
  if (!fs::is_directory(leaf.parent_path())) {
    throw InputError("write_shape_collection: the parent folder of '" + dir + "' does not exist");
  }
  static std::atomic<unsigned> counter{0};
  const fs::path tmp =
      leaf.parent_path() / ("." + leaf.filename().string() + ".tmp" + std::to_string(::getpid()) +
                            "_" + std::to_string(counter++));
  fs::remove_all(tmp, ec);
  if (!fs::create_directory(tmp, ec) || ec) {
    throw std::runtime_error("write_shape_collection: cannot create '" + tmp.string() +
                             "': " + ec.message());
  }
  try {
    const CollectionKind kind = c.manifest.kind;
    if (kind == CollectionKind::kMesh) {
      WriteMeshOptions mesh_options;
      mesh_options.binary = options.binary_template;
      write_mesh((tmp / kTemplate).string(), c.template_mesh, mesh_options);
    }
    write_npy_shape_stack((tmp / shapes_file(kind)).string(), c.shapes);
    if (!c.normals.empty()) write_npy_shape_stack((tmp / kNormals).string(), c.normals);
    if (c.params.size() > 0) {
      write_npy((tmp / kParams).string(),
                make_npy_array<float>({c.params.rows(), c.params.cols()}, c.params.data()));
    }
    write_text_file((tmp / kSplit).string(), split_to_json(c.split).dump(1) + "\n");
    write_text_file((tmp / kManifest).string(), manifest_to_json(c).dump(2) + "\n");
    if (options.write_extra_files) options.write_extra_files(tmp.string());
    move_into_place(tmp, leaf, options.overwrite);
  } catch (...) {
    fs::remove_all(tmp, ec);
    throw;
  }
}

ShapeCollection read_shape_collection(const std::string& dir) {
  const fs::path root(dir);
  if (!fs::is_directory(root)) {
    throw InputError("read_shape_collection: '" + dir + "' is not a folder");
  }
  const std::string manifest_path = (root / kManifest).string();
  const json j = parse_json_file(manifest_path);
  const JsonReader r(manifest_path);
  if (!j.is_object()) r.fail("(top level)", "expected a JSON object");

  ShapeCollection c;
  CollectionManifest& m = c.manifest;
  const std::int64_t version = r.integer(j, "format_version", "format_version");
  if (version != kShapeCollectionFormatVersion) {
    r.fail("format_version", "is " + std::to_string(version) + ", this build reads version " +
                                 std::to_string(kShapeCollectionFormatVersion));
  }
  m.name = r.string(j, "name", "name");
  const std::string kind = r.string(j, "kind", "kind");
  if (kind == "mesh") {
    m.kind = CollectionKind::kMesh;
  } else if (kind == "points") {
    m.kind = CollectionKind::kPoints;
  } else {
    r.fail("kind", "is '" + kind + "', expected \"mesh\" or \"points\"");
  }
  m.units = r.string(j, "units", "units");
  m.family = r.string(j, "family", "family");
  m.source = r.string(j, "source", "source");
  m.parameter_names = r.strings(j, "parameter_names", "parameter_names");
  const json& counts = r.object(j, "counts", "counts");
  const std::int64_t count_shapes = r.integer(counts, "shapes", "counts.shapes");
  const char* points_key = m.kind == CollectionKind::kMesh ? "vertices" : "points";
  const std::int64_t count_points =
      r.integer(counts, points_key, std::string("counts.") + points_key);
  if (j.contains("normalization")) {
    const json& n = r.object(j, "normalization", "normalization");
    m.normalization.applied = r.boolean(n, "applied", "normalization.applied");
    m.normalization.scale = r.number(n, "scale", "normalization.scale");
    const std::string axis = r.string(n, "up_axis", "normalization.up_axis");
    if (axis != "x" && axis != "y" && axis != "z") {
      r.fail("normalization.up_axis", "is '" + axis + "', expected \"x\", \"y\" or \"z\"");
    }
    m.normalization.up_axis = axis[0] - 'x';
    m.normalization.target_height = r.number(n, "target_height", "normalization.target_height");
    m.normalization.source_units = r.string(n, "source_units", "normalization.source_units");
  }
  if (j.contains("shape_names")) m.shape_names = r.strings(j, "shape_names", "shape_names");
  if (j.contains("attributes")) {
    for (const auto& [key, value] : r.object(j, "attributes", "attributes").items()) {
      if (!value.is_string()) {
        r.fail("attributes." + key, std::string("expected a string, found ") + value.type_name());
      }
      m.attributes[key] = value.get<std::string>();
    }
  }

  // Which optional files the folder has; when the manifest lists its files they must agree.
  const std::string shapes_name = shapes_file(m.kind);
  const bool has_normals = m.kind == CollectionKind::kPoints && fs::exists(root / kNormals);
  const bool has_params = fs::exists(root / kParams);
  if (j.contains("files")) {
    const json& files = r.object(j, "files", "files");
    for (const auto& [key, value] : files.items()) {
      if (!value.is_string()) {
        r.fail("files." + key, std::string("expected a file name, found ") + value.type_name());
      }
      if (!fs::exists(root / value.get<std::string>())) {
        throw InputError("read_shape_collection: '" + (root / value.get<std::string>()).string() +
                         "' does not exist (listed in '" + manifest_path + "' field 'files." + key +
                         "')");
      }
    }
    if (has_normals && !files.contains("normals")) {
      r.fail("files", std::string("does not list '") + kNormals + "', which the folder has");
    }
    if (has_params && !files.contains("params")) {
      r.fail("files", std::string("does not list '") + kParams + "', which the folder has");
    }
  }

  const std::string shapes_path = (root / shapes_name).string();
  detail::require_nonempty_file(
      "read_shape_collection: " + m.name + " (kind " + kind + ") needs " + shapes_name,
      shapes_path);
  c.shapes = read_float32_stack(shapes_path);
  if (c.shapes.num_shapes != count_shapes) {
    r.fail("counts.shapes", "is " + std::to_string(count_shapes) + " but '" + shapes_path +
                                "' holds " + std::to_string(c.shapes.num_shapes) + " shapes");
  }
  if (c.shapes.num_points != count_points) {
    r.fail(std::string("counts.") + points_key,
           "is " + std::to_string(count_points) + " but '" + shapes_path + "' has " +
               std::to_string(c.shapes.num_points) + " per shape");
  }

  if (m.kind == CollectionKind::kMesh) {
    const std::string template_path = (root / kTemplate).string();
    detail::require_nonempty_file(
        "read_shape_collection: kind mesh needs " + std::string(kTemplate), template_path);
    c.template_mesh = read_mesh(template_path);
    if (c.template_mesh.V.rows() != c.shapes.num_points) {
      throw InputError("read_shape_collection: '" + template_path + "' has " +
                       std::to_string(c.template_mesh.V.rows()) + " vertices but '" + shapes_path +
                       "' has " + std::to_string(c.shapes.num_points) +
                       " per shape; expected them to match");
    }
    if (counts.contains("faces") &&
        r.integer(counts, "faces", "counts.faces") != c.template_mesh.F.rows()) {
      r.fail("counts.faces", "is " + counts["faces"].dump() + " but '" + template_path + "' has " +
                                 std::to_string(c.template_mesh.F.rows()) + " faces");
    }
  } else if (has_normals) {
    const std::string normals_path = (root / kNormals).string();
    c.normals = read_float32_stack(normals_path);
    if (c.normals.num_shapes != c.shapes.num_shapes ||
        c.normals.num_points != c.shapes.num_points) {
      throw InputError("read_shape_collection: '" + normals_path + "' has shape (" +
                       std::to_string(c.normals.num_shapes) + ", " +
                       std::to_string(c.normals.num_points) + ", 3), expected (" +
                       std::to_string(c.shapes.num_shapes) + ", " +
                       std::to_string(c.shapes.num_points) + ", 3) as '" + shapes_path + "'");
    }
  }

  if (has_params) {
    const std::string params_path = (root / kParams).string();
    const NpyArray a = read_npy(params_path);
    if (a.dtype != NpyDtype::kFloat32 || a.shape.size() != 2) {
      throw InputError("read_shape_collection: '" + params_path + "' holds " +
                       npy_dtype_descr(a.dtype) + " of rank " + std::to_string(a.shape.size()) +
                       ", expected float32 ('<f4') of shape (S, P)");
    }
    if (a.shape[0] != c.shapes.num_shapes ||
        a.shape[1] != static_cast<std::int64_t>(m.parameter_names.size())) {
      throw InputError("read_shape_collection: '" + params_path + "' has shape (" +
                       std::to_string(a.shape[0]) + ", " + std::to_string(a.shape[1]) +
                       "), expected (" + std::to_string(c.shapes.num_shapes) + ", " +
                       std::to_string(m.parameter_names.size()) +
                       ") (S shapes by the manifest's parameter_names)");
    }
    c.params = Eigen::Map<const RowMatrixXf>(a.data<float>(), a.shape[0], a.shape[1]);
  } else if (!m.parameter_names.empty()) {
    r.fail("parameter_names", "lists " + std::to_string(m.parameter_names.size()) +
                                  " parameters but '" + (root / kParams).string() +
                                  "' does not exist");
  }

  const std::string split_path = (root / kSplit).string();
  const json sj = parse_json_file(split_path);
  const JsonReader sr(split_path);
  if (!sj.is_object()) sr.fail("(top level)", "expected a JSON object");
  c.split.train = sr.indices(sj, "train", "train");
  c.split.test = sr.indices(sj, "test", "test");
  const json& seed = sr.field(sj, "seed", "seed");
  if (!seed.is_number_unsigned() && !(seed.is_number_integer() && seed.get<std::int64_t>() >= 0)) {
    sr.fail("seed", "expected a non-negative integer");
  }
  c.split.seed = seed.get<std::uint64_t>();
  c.split.test_fraction = sr.number(sj, "test_fraction", "test_fraction");
  require_split(c.split, c.shapes.num_shapes, "read_shape_collection: '" + split_path + "'");

  validate_shape_collection(c, "read_shape_collection: '" + dir + "'");

  std::set<std::string> known = {kManifest, kSplit, shapes_name, kParams};
  known.insert(m.kind == CollectionKind::kMesh ? kTemplate : kNormals);
  for (const auto& entry : fs::directory_iterator(root)) {
    const std::string name = entry.path().filename().string();
    if (known.count(name) == 0) c.extra_files.push_back(name);
  }
  std::sort(c.extra_files.begin(), c.extra_files.end());
  return c;
}

}  // namespace arapd::geometry
