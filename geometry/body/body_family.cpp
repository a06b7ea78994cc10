#include "geometry/body/body_family.h"

#include <algorithm>
#include <cmath>
#include <exception>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "geometry/body/body_family_internal.h"
#include "geometry/core/error.h"
#include "geometry/core/file_util.h"
#include "geometry/io/npy.h"
#include "geometry/io/read_mesh.h"

namespace arapd::geometry {
namespace detail {

std::uint64_t mix_seed(std::uint64_t seed, std::uint64_t stream) {
  // splitmix64 (Steele, Lea & Flood 2014) of the seed, offset by the stream.
  std::uint64_t z = seed + 0x9E3779B97F4A7C15ull * (stream + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

Eigen::Vector3d random_bounded_rotation(FamilyRng& rng, const Eigen::Vector3d& bound) {
  Eigen::Vector3d zyx;
  for (int a = 2; a >= 0; --a) zyx(a) = rng.uniform(-bound(a), bound(a));
  return axis_angle_from_rotation(
      rotation_from_euler("ZYX", Eigen::Vector3d(zyx.z(), zyx.y(), zyx.x())));
}

void round_pose_to_float(Pose* pose) {
  pose->rotations = pose->rotations.cast<float>().cast<double>();
}

}  // namespace detail

namespace {

constexpr int kBodyModelFormatVersion = 1;
constexpr const char* kBodyModelFile = "body_model.json";
constexpr const char* kSkinJointsFile = "skin_joints.npy";
constexpr const char* kSkinWeightsFile = "skin_weights.npy";

const char* family_name(FamilyKind f) {
  return f == FamilyKind::kHuman ? "human" : "animal";
}

void check_options(const BodyFamilyOptions& o) {
  auto fail = [](const std::string& what) {
    throw InputError("body family options: " + what);
  };
  if (o.count < 1) fail("count is " + std::to_string(o.count) + ", expected >= 1");
  if (o.vertices < 4) fail("vertices is " + std::to_string(o.vertices) + ", expected >= 4");
  if (!(o.height > 0) || !std::isfinite(o.height)) {
    fail("height is " + std::to_string(o.height) + ", expected a positive number of metres");
  }
  if (!(o.shape_sigma >= 0) || !std::isfinite(o.shape_sigma)) {
    fail("shape_sigma is " + std::to_string(o.shape_sigma) + ", expected >= 0");
  }
  if (!(o.test_fraction >= 0 && o.test_fraction < 1)) {
    fail("test_fraction is " + std::to_string(o.test_fraction) + ", expected in [0, 1)");
  }
}

detail::FamilyRig make_rig(const BodyFamilyOptions& options) {
  check_options(options);
  detail::FamilyRig rig = options.family == FamilyKind::kHuman ? detail::make_human_rig(options)
                                                               : detail::make_animal_rig(options);
  // Float32-exact template: template.ply stores float32, so the model read back is the same.
  rig.model.mesh.V = rig.model.mesh.V.cast<float>().cast<double>();
  rig.model.check();
  return rig;
}

std::string number(double x) {
  std::string s = std::to_string(x);
  while (s.size() > 1 && s.back() == '0') s.pop_back();
  if (!s.empty() && s.back() == '.') s.pop_back();
  return s;
}

}  // namespace

BodyFamilyOptions family_options(const CollectionManifest& mf, Index vertices) {
  BodyFamilyOptions o;
  if (mf.family == "human") {
    o.family = FamilyKind::kHuman;
  } else if (mf.family == "animal") {
    o.family = FamilyKind::kAnimal;
  } else {
    throw InputError("manifest family \"" + mf.family +
                     "\" is not a built-in family (human or animal): no generator to draw from");
  }
  auto attribute = [&](const std::string& key) -> const std::string& {
    const auto it = mf.attributes.find(key);
    if (it == mf.attributes.end())
      throw InputError("manifest attributes: no \"" + key + "\" (the " + mf.family +
                       " generator needs it)");
    return it->second;
  };
  auto number_of = [&](const std::string& key) {
    const std::string& text = attribute(key);
    std::size_t used = 0;
    double value = 0;
    try {
      value = std::stod(text, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != text.size())
      throw InputError("manifest attributes: \"" + key + "\" is \"" + text +
                       "\", expected a number");
    return value;
  };
  const std::string& poses = attribute("poses");
  if (poses == "motion") {
    o.poses = PoseSource::kMotion;
  } else if (poses == "random") {
    o.poses = PoseSource::kRandom;
  } else {
    throw InputError("manifest attributes: \"poses\" is \"" + poses +
                     "\", expected motion or random");
  }
  const std::string& seed = attribute("seed");
  std::size_t used = 0;  // stays 0 when stoull throws (not a number, or past 64 bits)
  try {
    o.seed = std::stoull(seed, &used);
  } catch (const std::exception&) {
  }
  if (seed.empty() || seed.find_first_not_of("0123456789") != std::string::npos ||
      used != seed.size())
    throw InputError("manifest attributes: \"seed\" is \"" + seed +
                     "\", expected a non-negative 64-bit integer");
  o.shape_sigma = number_of("shape_sigma");
  if (o.family == FamilyKind::kHuman) {
    o.bvh_path = attribute("bvh");
    o.height = number_of("height");
  }
  o.vertices = vertices;
  return o;
}

BodyModel make_body_model(const BodyFamilyOptions& options) {
  return make_rig(options).model;
}

ShapeCollection make_body_family(const BodyFamilyOptions& options, BodyModel* model) {
  detail::FamilyRig rig = make_rig(options);
  const BodyModel& m = rig.model;
  const Index J = m.skeleton.num_joints();
  const Index K = m.num_shape_parameters();

  // Poses and shape parameters draw from separate streams: switching the pose source keeps the
  // shape parameters of every shape.
  detail::FamilyRng pose_rng(detail::mix_seed(options.seed, 1));
  detail::FamilyRng beta_rng(detail::mix_seed(options.seed, 2));
  std::vector<std::string> names;
  std::vector<Pose> poses = options.family == FamilyKind::kHuman
                                ? detail::human_poses(rig, options, pose_rng, &names)
                                : detail::animal_poses(rig, options, pose_rng, &names);

  ShapeCollection c;
  CollectionManifest& mf = c.manifest;
  mf.name = family_name(options.family);
  mf.kind = CollectionKind::kMesh;
  mf.units = "m";
  mf.family = family_name(options.family);
  mf.source = rig.source;
  for (const Joint& j : m.skeleton.joints) {
    for (const char* axis : {".rx", ".ry", ".rz"}) mf.parameter_names.push_back(j.name + axis);
  }
  for (const ShapeParameter& p : m.parameters) mf.parameter_names.push_back("beta." + p.name);
  mf.shape_names = names;
  mf.attributes["body_model"] = kBodyModelFile;
  mf.attributes["poses"] = options.poses == PoseSource::kMotion ? "motion" : "random";
  mf.attributes["seed"] = std::to_string(options.seed);
  mf.attributes["shape_sigma"] = number(options.shape_sigma);
  mf.attributes["params"] = "axis-angle rotation per joint (radians, joint-major), then beta";
  if (options.family == FamilyKind::kHuman) {
    mf.attributes["bvh"] = options.bvh_path;
    mf.attributes["height"] = number(options.height);
  }

  c.template_mesh = m.mesh;
  c.shapes = ShapeStack(options.count, m.mesh.V.rows());
  c.params.resize(options.count, 3 * J + K);
  const double clip = 3.0 * options.shape_sigma;
  std::vector<Eigen::VectorXd> betas(static_cast<std::size_t>(options.count));
  for (std::int64_t k = 0; k < options.count; ++k) {
    Pose& pose = poses[static_cast<std::size_t>(k)];
    detail::round_pose_to_float(&pose);
    Eigen::VectorXd& beta = betas[static_cast<std::size_t>(k)];
    beta.resize(K);
    for (Index i = 0; i < K; ++i) {
      beta(i) = std::clamp(options.shape_sigma * beta_rng.normal(), -clip, clip);
    }
    beta = beta.cast<float>().cast<double>();  // params.npy is float32: store what was used
    for (Index j = 0; j < J; ++j) {
      for (int a = 0; a < 3; ++a) c.params(k, 3 * j + a) = static_cast<float>(pose.rotations(j, a));
    }
    for (Index i = 0; i < K; ++i) c.params(k, 3 * J + i) = static_cast<float>(beta(i));
  }
  // One parallel region over the shapes (the skinning inside each runs serially, as a nested
  // region): a small template gains nothing from threads per shape, and a fork per shape costs
  // much on a busy machine. Parameters were drawn above, so the result is thread-independent.
  std::vector<std::exception_ptr> errors(static_cast<std::size_t>(options.count));
#pragma omp parallel for schedule(dynamic, 8)
  for (std::int64_t k = 0; k < options.count; ++k) {
    const std::size_t i = static_cast<std::size_t>(k);
    try {
      c.shapes.shape(k) = pose_body(m, poses[i], betas[i]).cast<float>();
    } catch (...) {
      errors[i] = std::current_exception();
    }
  }
  for (const std::exception_ptr& e : errors) {
    if (e) std::rethrow_exception(e);
  }
  c.split = make_split(options.count, options.test_fraction, options.seed);
  if (model != nullptr) *model = std::move(rig.model);
  return c;
}

void write_body_family(const std::string& dir, const ShapeCollection& collection,
                       const BodyModel& model, bool overwrite) {
  model.check();
  if (model.mesh.V.rows() != collection.template_mesh.V.rows() ||
      model.mesh.F.rows() != collection.template_mesh.F.rows() ||
      model.mesh.F != collection.template_mesh.F) {
    throw InputError("write_body_family: the model's template (" +
                     std::to_string(model.mesh.V.rows()) + " vertices, " +
                     std::to_string(model.mesh.F.rows()) +
                     " faces) is not the collection's template (" +
                     std::to_string(collection.template_mesh.V.rows()) + " vertices, " +
                     std::to_string(collection.template_mesh.F.rows()) + " faces)");
  }
  nlohmann::ordered_json j;
  j["format_version"] = kBodyModelFormatVersion;
  j["units"] = collection.manifest.units;
  j["files"] = {{"template", "template.ply"},
                {"skin_joints", kSkinJointsFile},
                {"skin_weights", kSkinWeightsFile}};
  j["joints"] = nlohmann::ordered_json::array();
  for (const Joint& joint : model.skeleton.joints) {
    nlohmann::ordered_json e;
    e["name"] = joint.name;
    e["parent"] = joint.parent;
    e["offset"] = {joint.offset.x(), joint.offset.y(), joint.offset.z()};
    j["joints"].push_back(e);
  }
  j["shape_parameters"] = nlohmann::ordered_json::array();
  for (const ShapeParameter& p : model.parameters) {
    nlohmann::ordered_json e;
    e["name"] = p.name;
    e["length"] = nlohmann::ordered_json::array();
    for (Index i : p.length) e["length"].push_back(model.skeleton.joints[i].name);
    e["girth"] = nlohmann::ordered_json::array();
    for (Index i : p.girth) e["girth"].push_back(model.skeleton.joints[i].name);
    e["overall"] = p.overall;
    e["gain"] = p.gain;
    j["shape_parameters"].push_back(e);
  }
  const std::string text = j.dump(2) + "\n";

  const Index V = model.weights.num_vertices();
  std::vector<std::int32_t> joints(static_cast<std::size_t>(4 * V));
  for (Index i = 0; i < V; ++i) {
    for (int s = 0; s < 4; ++s) joints[4 * i + s] = model.weights.joint(i, s);
  }
  WriteShapeCollectionOptions w;
  w.overwrite = overwrite;
  w.write_extra_files = [&](const std::string& temp) {
    const std::filesystem::path d(temp);
    write_file_atomically((d / kBodyModelFile).string(), text);
    write_npy((d / kSkinJointsFile).string(), make_npy_array<std::int32_t>({V, 4}, joints.data()));
    write_npy((d / kSkinWeightsFile).string(),
              make_npy_array<double>({V, 4}, model.weights.weight.data()));
  };
  write_shape_collection(dir, collection, w);
}

BodyModel read_body_model(const std::string& dir) {
  const std::filesystem::path d(dir);
  const std::string json_path = (d / kBodyModelFile).string();
  std::ifstream in(json_path, std::ios::binary);
  if (!in) {
    throw InputError("read_body_model: '" + json_path +
                     "' is missing: the folder holds no body model (write_body_family makes one)");
  }
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw InputError("read_body_model: '" + json_path + "' is not valid JSON: " + e.what());
  }
  auto fail = [&](const std::string& what) -> void {
    throw InputError("read_body_model: '" + json_path + "': " + what);
  };
  BodyModel m;
  try {
    if (!j.is_object()) fail("expected a JSON object");
    if (!j.contains("format_version") || j["format_version"] != kBodyModelFormatVersion) {
      fail("format_version missing or not " + std::to_string(kBodyModelFormatVersion));
    }
    if (!j.contains("joints") || !j["joints"].is_array() || j["joints"].empty()) {
      fail("\"joints\" missing or empty, expected an array of {name, parent, offset}");
    }
    for (const auto& e : j["joints"]) {
      Joint joint;
      joint.name = e.at("name").get<std::string>();
      joint.parent = e.at("parent").get<Index>();
      const auto& o = e.at("offset");
      if (!o.is_array() || o.size() != 3)
        fail("joint '" + joint.name + "': offset is not 3 numbers");
      joint.offset = Eigen::Vector3d(o[0].get<double>(), o[1].get<double>(), o[2].get<double>());
      m.skeleton.joints.push_back(joint);
    }
    m.skeleton.check();
    if (!j.contains("shape_parameters") || !j["shape_parameters"].is_array()) {
      fail("\"shape_parameters\" missing, expected an array");
    }
    for (const auto& e : j["shape_parameters"]) {
      ShapeParameter p;
      p.name = e.at("name").get<std::string>();
      for (const char* key : {"length", "girth"}) {
        for (const auto& n : e.at(key)) {
          const Index idx = m.skeleton.find(n.get<std::string>());
          if (idx < 0) {
            fail("shape parameter '" + p.name + "' names joint '" + n.get<std::string>() +
                 "', which the skeleton does not have");
          }
          (std::string(key) == "length" ? p.length : p.girth).push_back(idx);
        }
      }
      p.overall = e.at("overall").get<bool>();
      p.gain = e.at("gain").get<double>();
      m.parameters.push_back(p);
    }
  } catch (const nlohmann::json::exception& e) {
    fail(std::string("wrong or missing field: ") + e.what());
  } catch (const InputError& e) {
    const std::string what = e.what();
    if (what.rfind("read_body_model:", 0) == 0) throw;
    fail(what);
  }

  m.mesh = read_mesh((d / "template.ply").string());
  const Index V = static_cast<Index>(m.mesh.V.rows());
  auto read_v_by_4 = [&](const char* name) {
    const std::string path = (d / name).string();
    NpyArray a = read_npy(path);
    if (a.shape.size() != 2 || a.shape[0] != V || a.shape[1] != 4) {
      std::string shape = "(";
      for (std::size_t i = 0; i < a.shape.size(); ++i) {
        shape += (i ? ", " : "") + std::to_string(a.shape[i]);
      }
      throw InputError("read_body_model: '" + path + "' has shape " + shape + "), expected (" +
                       std::to_string(V) + ", 4) to match template.ply");
    }
    return std::make_pair(path, a.to_double());
  };
  const auto [joints_path, joint_values] = read_v_by_4(kSkinJointsFile);
  const auto [weights_path, weight_values] = read_v_by_4(kSkinWeightsFile);
  m.weights.joint.resize(V, 4);
  m.weights.weight.resize(V, 4);
  for (Index i = 0; i < V; ++i) {
    for (int s = 0; s < 4; ++s) {
      const double jv = joint_values[4 * i + s];
      if (jv != std::floor(jv) || jv < 0 || jv >= m.skeleton.num_joints()) {
        throw InputError("read_body_model: '" + joints_path + "': vertex " + std::to_string(i) +
                         " names joint " + number(jv) + ", expected an integer in [0, " +
                         std::to_string(m.skeleton.num_joints()) + ")");
      }
      m.weights.joint(i, s) = static_cast<Index>(jv);
      m.weights.weight(i, s) = weight_values[4 * i + s];
    }
  }
  try {
    m.weights.check(m.skeleton.num_joints());
  } catch (const InputError& e) {
    throw InputError("read_body_model: '" + weights_path + "': " + e.what());
  }
  return m;
}

}  // namespace arapd::geometry
