// Tests of the built-in families: the human and animal templates are single closed genus-0
// edge-manifold surfaces at 300, 1500 and 6890 vertices; drawn shapes are finite, valid,
// deterministic for a seed, posed without placement (no root translation, no heading), and
// reproduced from params.npy by the model, also after a write/read round trip; bad folders name
// the file. Each test builds at most a few small models (about a second each).
#include "geometry/body/body_family.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <ostream>
#include <sstream>
#include <string>
#include <tuple>

#include "geometry/body/read_bvh.h"
#include "geometry/core/error.h"
#include "geometry/io/npy.h"
#include "geometry/mesh/genus0_check.h"
#include "geometry/mesh/validate_mesh.h"

namespace arapd::geometry {

// Readable test names in ctest ("... GetParam() = (human, 300)").
void PrintTo(FamilyKind f, std::ostream* os) {
  *os << (f == FamilyKind::kHuman ? "human" : "animal");
}

namespace {

constexpr const char* kClip = "/usr/share/assimp/models/BVH/01_01.bvh";

bool have_clip() {
  return std::filesystem::exists(kClip);
}

#define REQUIRE_CLIP_FOR(family)                                               \
  if ((family) == FamilyKind::kHuman && !have_clip()) {                        \
    GTEST_SKIP() << kClip << " is missing (Debian package assimp-testmodels)"; \
  }

struct Family {
  BodyFamilyOptions options;
  ShapeCollection collection;
  BodyModel model;
};

BodyFamilyOptions options_for(FamilyKind f, Index vertices, PoseSource poses, std::uint64_t seed,
                              std::int64_t count) {
  BodyFamilyOptions o;
  o.family = f;
  o.vertices = vertices;
  o.poses = poses;
  o.seed = seed;
  o.count = count;
  o.test_fraction = 0.25;
  return o;
}

// One family per distinct option set, built once per test program.
const Family& family(FamilyKind f, Index vertices, PoseSource poses = PoseSource::kMotion,
                     std::uint64_t seed = 7, std::int64_t count = 8) {
  static std::map<std::tuple<int, Index, int, std::uint64_t, std::int64_t>, Family> cache;
  const auto key =
      std::make_tuple(static_cast<int>(f), vertices, static_cast<int>(poses), seed, count);
  auto it = cache.find(key);
  if (it == cache.end()) {
    Family fam;
    fam.options = options_for(f, vertices, poses, seed, count);
    fam.collection = make_body_family(fam.options, &fam.model);
    it = cache.emplace(key, std::move(fam)).first;
  }
  return it->second;
}

// Pose and beta of shape k, decoded from params.npy.
std::pair<Pose, Eigen::VectorXd> params_of(const Family& fam, std::int64_t k) {
  const Index J = fam.model.skeleton.num_joints();
  const Index K = fam.model.num_shape_parameters();
  Pose pose = Pose::rest(J);
  for (Index j = 0; j < J; ++j) {
    for (int a = 0; a < 3; ++a) pose.rotations(j, a) = fam.collection.params(k, 3 * j + a);
  }
  Eigen::VectorXd beta(K);
  for (Index i = 0; i < K; ++i) beta(i) = fam.collection.params(k, 3 * J + i);
  return {pose, beta};
}

double max_abs_diff(const MatrixX3d& a, const Eigen::Map<const MatrixX3f>& b) {
  return (a - b.cast<double>()).cwiseAbs().maxCoeff();
}

std::string family_label(FamilyKind f) {
  return f == FamilyKind::kHuman ? "human" : "animal";
}

class BodyFamilySizes : public ::testing::TestWithParam<std::tuple<FamilyKind, int>> {};

TEST_P(BodyFamilySizes, TemplateIsOneClosedGenus0Manifold) {
  const auto [f, vertices] = GetParam();
  REQUIRE_CLIP_FOR(f);
  const Family& fam = family(f, vertices);
  EXPECT_EQ(fam.model.mesh.V.rows(), vertices);
  const Genus0Check check = genus0_check(fam.model.mesh.F);
  EXPECT_TRUE(check.ok) << check.reason;
  const MeshReport report = validate_mesh(fam.model.mesh);
  EXPECT_TRUE(report.ok()) << report.summary();
  EXPECT_FALSE(report.has(MeshIssueKind::kDegenerateFace)) << report.summary();
  EXPECT_FALSE(report.has(MeshIssueKind::kIsolatedVertex)) << report.summary();
  EXPECT_EQ(fam.collection.template_mesh.F, fam.model.mesh.F);
  EXPECT_EQ(fam.collection.template_mesh.V, fam.model.mesh.V);
  EXPECT_NO_THROW(fam.model.check());
  EXPECT_GE(fam.model.num_shape_parameters(), 7);
}

TEST_P(BodyFamilySizes, ShapesAreFiniteValidAndMatchTheirParameters) {
  const auto [f, vertices] = GetParam();
  REQUIRE_CLIP_FOR(f);
  const Family& fam = family(f, vertices);
  const ShapeCollection& c = fam.collection;
  EXPECT_NO_THROW(validate_shape_collection(c));
  ASSERT_EQ(c.shapes.num_shapes, 8);
  ASSERT_EQ(c.shapes.num_points, vertices);
  const Index J = fam.model.skeleton.num_joints();
  ASSERT_EQ(c.params.cols(), 3 * J + fam.model.num_shape_parameters());
  ASSERT_EQ(c.manifest.parameter_names.size(), static_cast<std::size_t>(c.params.cols()));
  EXPECT_EQ(c.manifest.parameter_names[0], fam.model.skeleton.joints[0].name + ".rx");
  EXPECT_EQ(c.manifest.parameter_names[3 * J], "beta.overall_scale");
  EXPECT_EQ(c.manifest.units, "m");
  EXPECT_EQ(c.manifest.family, family_label(f));
  EXPECT_EQ(c.manifest.shape_names.size(), 8u);
  EXPECT_EQ(c.split.test.size(), 2u);
  for (std::int64_t k = 0; k < c.shapes.num_shapes; ++k) {
    TriMesh posed{c.shapes.shape(k).cast<double>(), c.template_mesh.F};
    ASSERT_TRUE(posed.V.allFinite()) << "shape " << k;
    const MeshReport report = validate_mesh(posed);
    EXPECT_TRUE(report.ok()) << "shape " << k << ": " << report.summary();
    const auto [pose, beta] = params_of(fam, k);
    EXPECT_LE(beta.cwiseAbs().maxCoeff(), 3.0 * fam.options.shape_sigma + 1e-6);
    // The shapes were made from the float32 parameters: only the float32 rounding of the
    // coordinates separates them.
    EXPECT_LT(max_abs_diff(pose_body(fam.model, pose, beta), c.shapes.shape(k)), 1e-6)
        << "shape " << k;
  }
  // Posed shapes differ from the template and from each other.
  for (std::int64_t k = 1; k < c.shapes.num_shapes; ++k) {
    EXPECT_GT((c.shapes.shape(k) - c.shapes.shape(0)).cwiseAbs().maxCoeff(), 1e-3) << k;
  }
}

TEST_P(BodyFamilySizes, RestPoseAndZeroShapeGiveTheTemplate) {
  const auto [f, vertices] = GetParam();
  REQUIRE_CLIP_FOR(f);
  const Family& fam = family(f, vertices);
  const BodyModel& m = fam.model;
  const MatrixX3d V = pose_body(m, Pose::rest(m.skeleton.num_joints()),
                                Eigen::VectorXd::Zero(m.num_shape_parameters()));
  EXPECT_LT((V - m.mesh.V).cwiseAbs().maxCoeff(), 1e-12);
}

TEST_P(BodyFamilySizes, ShapesDifferByDeformationNotPlacement) {
  const auto [f, vertices] = GetParam();
  REQUIRE_CLIP_FOR(f);
  const Family& fam = family(f, vertices);
  for (std::int64_t k = 0; k < fam.collection.shapes.num_shapes; ++k) {
    const auto [pose, beta] = params_of(fam, k);
    // The root sits at its (shaped) rest offset: no translation.
    const Skeleton shaped = shaped_skeleton(fam.model, beta);
    const auto G = forward_kinematics(shaped, pose);
    EXPECT_LT((G[0].translation() - shaped.joints[0].offset).norm(), 1e-12);
    // Heading removed: the root's forward axis (+z) seen from above points along +z.
    const Eigen::Vector3d forward = G[0].linear() * Eigen::Vector3d::UnitZ();
    EXPECT_LT(std::abs(forward.x()), 1e-5) << "shape " << k;
    EXPECT_GT(forward.z(), 0.0) << "shape " << k;
  }
}

INSTANTIATE_TEST_SUITE_P(Families, BodyFamilySizes,
                         ::testing::Combine(::testing::Values(FamilyKind::kHuman,
                                                              FamilyKind::kAnimal),
                                            ::testing::Values(300, 1500)),
                         [](const auto& info) {
                           return family_label(std::get<0>(info.param)) + "_" +
                                  std::to_string(std::get<1>(info.param));
                         });

class BodyFamilyKinds : public ::testing::TestWithParam<FamilyKind> {};

TEST_P(BodyFamilyKinds, DeterministicForASeed) {
  const FamilyKind f = GetParam();
  REQUIRE_CLIP_FOR(f);
  const ShapeCollection& a = family(f, 300).collection;
  const ShapeCollection again = make_body_family(options_for(f, 300, PoseSource::kMotion, 7, 8));
  EXPECT_EQ(a.shapes.data, again.shapes.data);
  EXPECT_EQ(a.params, again.params);
  EXPECT_EQ(a.template_mesh.V, again.template_mesh.V);
  EXPECT_EQ(a.split.test, again.split.test);
  // Another seed draws other shape parameters (and animal gaits): other vertices.
  const ShapeCollection other = make_body_family(options_for(f, 300, PoseSource::kMotion, 8, 8));
  EXPECT_EQ(a.template_mesh.V, other.template_mesh.V);
  EXPECT_NE(a.shapes.data, other.shapes.data);
  EXPECT_NE(a.params, other.params);
}

TEST_P(BodyFamilyKinds, RandomPosesAreBoundedAndRootFree) {
  const FamilyKind f = GetParam();
  REQUIRE_CLIP_FOR(f);
  const Family& fam = family(f, 300, PoseSource::kRandom, 3);
  const Family& motion = family(f, 300, PoseSource::kMotion, 3);
  const Index J = fam.model.skeleton.num_joints();
  const Index K = fam.model.num_shape_parameters();
  for (std::int64_t k = 0; k < fam.collection.shapes.num_shapes; ++k) {
    const auto [pose, beta] = params_of(fam, k);
    EXPECT_EQ(pose.rotations.row(0).norm(), 0.0);
    // Euler angles within 30 degrees per axis: at most sqrt(3) * 30 degrees in total.
    EXPECT_LT(pose.rotations.rowwise().norm().maxCoeff(), std::sqrt(3.0) * M_PI / 6 + 1e-6);
    EXPECT_GT(pose.rotations.rowwise().norm().maxCoeff(), 0.05);
    // The pose source does not change the shape parameters.
    EXPECT_EQ(fam.collection.params.row(k).tail(K), motion.collection.params.row(k).tail(K));
    EXPECT_EQ(fam.collection.manifest.shape_names[k], "random");
  }
  EXPECT_EQ(fam.collection.params.cols(), 3 * J + K);
  EXPECT_EQ(fam.collection.manifest.attributes.at("poses"), "random");
}

INSTANTIATE_TEST_SUITE_P(Families, BodyFamilyKinds,
                         ::testing::Values(FamilyKind::kHuman, FamilyKind::kAnimal),
                         [](const auto& info) { return family_label(info.param); });

TEST(HumanFamily, MotionFramesAreSubsampledEvenlyWithHeadingRemoved) {
  if (!have_clip()) GTEST_SKIP() << kClip << " is missing";
  const Family& fam = family(FamilyKind::kHuman, 300);
  const BvhMotion clip = end_sites_as_joints(read_bvh(kClip));
  const std::int64_t F = static_cast<std::int64_t>(clip.frames.size()), S = 8;
  ASSERT_EQ(fam.model.skeleton.num_joints(), clip.skeleton.num_joints());
  EXPECT_EQ(fam.model.skeleton.joints[2].name, "LeftUpLeg");
  for (std::int64_t k = 0; k < S; ++k) {
    const std::int64_t frame = (2 * k + 1) * F / (2 * S);
    EXPECT_EQ(fam.collection.manifest.shape_names[k], "frame " + std::to_string(frame));
    const auto [pose, beta] = params_of(fam, k);
    // Non-root joints: the clip's rotations (to float32 rounding).
    for (Index j = 1; j < clip.skeleton.num_joints(); ++j) {
      const Eigen::Matrix3d want = rotation_from_axis_angle(clip.frames[frame].rotations.row(j));
      const Eigen::Matrix3d got = rotation_from_axis_angle(pose.rotations.row(j));
      EXPECT_LT((want - got).cwiseAbs().maxCoeff(), 1e-6) << "frame " << frame << " joint " << j;
    }
    // Root: the clip's rotation up to a turn about the vertical axis.
    const Eigen::Matrix3d R =
        rotation_from_axis_angle(pose.rotations.row(0)) *
        rotation_from_axis_angle(clip.frames[frame].rotations.row(0)).transpose();
    EXPECT_LT((R * Eigen::Vector3d::UnitY() - Eigen::Vector3d::UnitY()).norm(), 1e-6);
  }
}

TEST(HumanFamily, TemplateIsScaledToTheHeightInMetres) {
  if (!have_clip()) GTEST_SKIP() << kClip << " is missing";
  const BodyModel& m = family(FamilyKind::kHuman, 300).model;
  const Eigen::RowVector3d extent = m.mesh.V.colwise().maxCoeff() - m.mesh.V.colwise().minCoeff();
  EXPECT_NEAR(extent.y(), 1.7, 1e-6);
  // CMU's rest pose is a T-pose: the arm span is about the height.
  EXPECT_GT(extent.x(), 1.4);
  EXPECT_LT(extent.x(), 1.9);
  EXPECT_LT(extent.z(), 0.6);
  EXPECT_EQ(m.skeleton.joints[0].name, "Hips");
  EXPECT_GE(m.skeleton.find("Head_end"), 31);
}

TEST(HumanFamily, MoreShapesThanFramesInterpolates) {
  if (!have_clip()) GTEST_SKIP() << kClip << " is missing";
  // A copy of the clip cut to 4 frames.
  const std::filesystem::path dir =
      std::filesystem::path(::testing::TempDir()) / "arapd_body_family_short_clip";
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "short.bvh").string();
  {
    std::ifstream in(kClip);
    std::ofstream out(path);
    std::string line;
    int frames_left = -1;
    while (std::getline(in, line) && frames_left != 0) {
      if (line.rfind("Frames:", 0) == 0) {
        out << "Frames: 4\n";
        continue;
      }
      out << line << "\n";
      if (line.rfind("Frame Time:", 0) == 0)
        frames_left = 4;
      else if (frames_left > 0)
        --frames_left;
    }
  }
  BodyFamilyOptions o = options_for(FamilyKind::kHuman, 300, PoseSource::kMotion, 1, 7);
  o.bvh_path = path;
  BodyModel model;
  const ShapeCollection c = make_body_family(o, &model);
  std::filesystem::remove_all(dir);
  ASSERT_EQ(c.shapes.num_shapes, 7);
  // t_k = k (F - 1) / (S - 1) = k / 2: frames 0, 0.5, 1, ..., 3.
  EXPECT_EQ(c.manifest.shape_names[0], "frame 0");
  EXPECT_EQ(c.manifest.shape_names[1], "frame 0.50");
  EXPECT_EQ(c.manifest.shape_names[6], "frame 3");
  for (std::int64_t k = 1; k < 7; ++k) {
    EXPECT_NE(c.params.row(k).head(9), c.params.row(k - 1).head(9)) << k;
  }
}

TEST(HumanFamily, AnotherSkeletonWorks) {
  // Boxing_Toes has 26 joints named differently (collars, LeftShoulder -> LeftElbow as the upper
  // arm, LeftHip -> LeftKnee as the thigh).
  const std::string clip = "/usr/share/assimp/models/BVH/Boxing_Toes.bvh";
  if (!std::filesystem::exists(clip)) GTEST_SKIP() << clip << " is missing";
  BodyFamilyOptions o = options_for(FamilyKind::kHuman, 300, PoseSource::kMotion, 2, 4);
  o.bvh_path = clip;
  BodyModel m;
  const ShapeCollection c = make_body_family(o, &m);
  const Genus0Check check = genus0_check(m.mesh.F);
  EXPECT_TRUE(check.ok) << check.reason;
  EXPECT_TRUE(validate_mesh(m.mesh).ok());
  EXPECT_NEAR(m.mesh.V.col(1).maxCoeff() - m.mesh.V.col(1).minCoeff(), 1.7, 1e-6);
  for (const ShapeParameter& p : m.parameters) {
    EXPECT_TRUE(p.overall || !p.length.empty() || !p.girth.empty()) << p.name;
  }
  EXPECT_NO_THROW(validate_shape_collection(c));
}

TEST(HumanFamily, SmplScaleVertexCount) {
  if (!have_clip()) GTEST_SKIP() << kClip << " is missing";
  const auto start = std::chrono::steady_clock::now();
  const Family& fam = family(FamilyKind::kHuman, 6890, PoseSource::kMotion, 7, 2);
  std::printf("[ timing ] human, 6890 vertices, 2 shapes: %.2f s\n",
              std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  EXPECT_EQ(fam.model.mesh.V.rows(), 6890);
  const Genus0Check check = genus0_check(fam.model.mesh.F);
  EXPECT_TRUE(check.ok) << check.reason;
  EXPECT_TRUE(validate_mesh(fam.model.mesh).ok());
}

TEST(HumanFamily, ThousandShapesTiming) {
  // Not a timed test: prints what the issue asks to measure (make human --count 1000
  // --vertices 1500 should take under a minute on the 2-core machine).
  if (!have_clip()) GTEST_SKIP() << kClip << " is missing";
  BodyFamilyOptions o = options_for(FamilyKind::kHuman, 1500, PoseSource::kMotion, 0, 1000);
  const auto start = std::chrono::steady_clock::now();
  const ShapeCollection c = make_body_family(o);
  std::printf("[ timing ] make_body_family human --count 1000 --vertices 1500: %.2f s\n",
              std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  EXPECT_EQ(c.shapes.num_shapes, 1000);
}

TEST(AnimalFamily, GaitsAreDrawnAndNamed) {
  const Family& fam = family(FamilyKind::kAnimal, 300, PoseSource::kMotion, 7, 24);
  int walk = 0, trot = 0, gallop = 0;
  for (const std::string& n : fam.collection.manifest.shape_names) {
    walk += n.rfind("walk", 0) == 0;
    trot += n.rfind("trot", 0) == 0;
    gallop += n.rfind("gallop", 0) == 0;
  }
  EXPECT_EQ(walk + trot + gallop, 24);
  EXPECT_GT(walk, 0);
  EXPECT_GT(trot, 0);
  EXPECT_GT(gallop, 0);
  const Skeleton& s = fam.model.skeleton;
  for (const char* name : {"pelvis", "spine1", "chest", "neck2", "head", "snout", "tail4", "l_hip",
                           "r_hock", "l_fore_toe", "r_wrist"}) {
    EXPECT_GE(s.find(name), 0) << name;
  }
  // About a metre from snout to rump, legs reach the ground plane y = 0.
  const Eigen::RowVector3d lo = fam.model.mesh.V.colwise().minCoeff();
  const Eigen::RowVector3d hi = fam.model.mesh.V.colwise().maxCoeff();
  EXPECT_GT(hi.z() - lo.z(), 1.0);
  EXPECT_LT(std::abs(lo.y()), 0.05);
  // Parameter names cover the quadruped's lengths and girths.
  const auto& names = fam.collection.manifest.parameter_names;
  for (const char* p : {"beta.leg_length", "beta.body_length", "beta.neck_length",
                        "beta.tail_length", "beta.body_girth", "beta.leg_girth"}) {
    EXPECT_NE(std::find(names.begin(), names.end(), p), names.end()) << p;
  }
}

TEST(BodyFamily, RejectsBadOptions) {
  BodyFamilyOptions o;
  o.family = FamilyKind::kAnimal;
  o.count = 0;
  EXPECT_THROW(make_body_family(o), InputError);
  o.count = 2;
  o.vertices = 3;
  EXPECT_THROW(make_body_family(o), InputError);
  o.vertices = 300;
  o.shape_sigma = -1;
  EXPECT_THROW(make_body_family(o), InputError);
  o.shape_sigma = 1;
  o.test_fraction = 1.0;
  EXPECT_THROW(make_body_family(o), InputError);
  BodyFamilyOptions h;
  h.bvh_path = "/nonexistent/clip.bvh";
  try {
    make_body_model(h);
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("clip.bvh"), std::string::npos) << e.what();
  }
}

// Write and read back a family folder.
class BodyFamilyFolder : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::path(::testing::TempDir()) /
           ("arapd_body_family_" +
            std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  std::string folder() const { return (dir_ / "family").string(); }

  void expect_error_naming(const std::string& file) const {
    try {
      read_body_model(folder());
      ADD_FAILURE() << "no InputError for a bad " << file;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(file), std::string::npos) << e.what();
    }
  }

  std::filesystem::path dir_;
};

TEST_F(BodyFamilyFolder, RoundTripRebuildsTheModel) {
  for (FamilyKind f : {FamilyKind::kHuman, FamilyKind::kAnimal}) {
    if (f == FamilyKind::kHuman && !have_clip()) continue;
    const Family& fam = family(f, 300);
    write_body_family(folder(), fam.collection, fam.model, /*overwrite=*/true);
    for (const char* file :
         {"manifest.json", "template.ply", "vertices.npy", "params.npy", "split.json",
          "body_model.json", "skin_joints.npy", "skin_weights.npy"}) {
      EXPECT_TRUE(std::filesystem::exists(std::filesystem::path(folder()) / file)) << file;
    }
    const ShapeCollection c = read_shape_collection(folder());
    const BodyModel m = read_body_model(folder());
    EXPECT_EQ(c.manifest.attributes.at("body_model"), "body_model.json");
    ASSERT_EQ(m.skeleton.num_joints(), fam.model.skeleton.num_joints());
    for (Index j = 0; j < m.skeleton.num_joints(); ++j) {
      EXPECT_EQ(m.skeleton.joints[j].name, fam.model.skeleton.joints[j].name);
      EXPECT_EQ(m.skeleton.joints[j].parent, fam.model.skeleton.joints[j].parent);
      EXPECT_EQ(m.skeleton.joints[j].offset, fam.model.skeleton.joints[j].offset);
    }
    EXPECT_EQ(m.mesh.V, fam.model.mesh.V);
    EXPECT_EQ(m.mesh.F, fam.model.mesh.F);
    EXPECT_EQ(m.weights.joint, fam.model.weights.joint);
    EXPECT_EQ(m.weights.weight, fam.model.weights.weight);
    ASSERT_EQ(m.num_shape_parameters(), fam.model.num_shape_parameters());
    for (Index i = 0; i < m.num_shape_parameters(); ++i) {
      EXPECT_EQ(m.parameters[i].name, fam.model.parameters[i].name);
      EXPECT_EQ(m.parameters[i].length, fam.model.parameters[i].length);
      EXPECT_EQ(m.parameters[i].girth, fam.model.parameters[i].girth);
      EXPECT_EQ(m.parameters[i].overall, fam.model.parameters[i].overall);
      EXPECT_EQ(m.parameters[i].gain, fam.model.parameters[i].gain);
    }
    // The model read back reproduces every stored shape from its stored parameters.
    const Index J = m.skeleton.num_joints();
    for (std::int64_t k = 0; k < c.shapes.num_shapes; ++k) {
      Pose pose = Pose::rest(J);
      for (Index j = 0; j < J; ++j) {
        for (int a = 0; a < 3; ++a) pose.rotations(j, a) = c.params(k, 3 * j + a);
      }
      const Eigen::VectorXd beta =
          c.params.row(k).tail(m.num_shape_parameters()).cast<double>().transpose();
      EXPECT_LT(max_abs_diff(pose_body(m, pose, beta), c.shapes.shape(k)), 1e-6)
          << family_label(f) << " shape " << k;
    }
  }
}

TEST_F(BodyFamilyFolder, BadFilesAreNamed) {
  const Family& fam = family(FamilyKind::kAnimal, 300);
  write_body_family(folder(), fam.collection, fam.model);
  // An existing folder is not replaced without overwrite.
  EXPECT_THROW(write_body_family(folder(), fam.collection, fam.model), InputError);
  const std::filesystem::path d(folder());
  const std::filesystem::path json = d / "body_model.json";
  std::stringstream original;
  original << std::ifstream(json).rdbuf();

  std::filesystem::remove(json);
  expect_error_naming("body_model.json");
  std::ofstream(json, std::ios::trunc) << "{\"format_version\": 1, \"joints\": [";
  expect_error_naming("body_model.json");
  std::ofstream(json, std::ios::trunc) << "{\"format_version\": 1, \"joints\": []}";
  expect_error_naming("body_model.json");
  std::string renamed = original.str();
  renamed.replace(renamed.find("\"l_knee\"", renamed.find("shape_parameters")), 8, "\"l_kne\"");
  std::ofstream(json, std::ios::trunc) << renamed;
  expect_error_naming("body_model.json");
  std::ofstream(json, std::ios::trunc) << original.str();
  EXPECT_NO_THROW(read_body_model(folder()));

  // Weights of the wrong size, weights that do not sum to one, a missing file.
  const std::string weights = (d / "skin_weights.npy").string();
  const NpyArray good = read_npy(weights);
  const std::vector<double> few(8, 0.25);
  write_npy(weights, make_npy_array<double>({2, 4}, few.data()));
  expect_error_naming("skin_weights.npy");
  std::vector<double> w = good.to_double();
  w[0] += 0.5;
  write_npy(weights, make_npy_array<double>(good.shape, w.data()));
  expect_error_naming("skin_weights.npy");
  write_npy(weights, good);
  std::filesystem::remove(d / "skin_joints.npy");
  expect_error_naming("skin_joints.npy");
}

TEST_F(BodyFamilyFolder, WriteRejectsAModelOfAnotherTemplate) {
  const Family& a = family(FamilyKind::kAnimal, 300);
  const Family& b = family(FamilyKind::kAnimal, 1500);
  EXPECT_THROW(write_body_family(folder(), a.collection, b.model), InputError);
  EXPECT_FALSE(std::filesystem::exists(folder()));
}

}  // namespace
}  // namespace arapd::geometry
