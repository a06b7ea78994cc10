// Tests of body_surface on a built-in stick figure (pelvis, spine, neck, head, two arms and two
// legs of three segments): topology and vertex count at 300, 1500 and 6890 vertices, distance to
// the bones, skinning weights (sparsity, normalisation, the bone -> joint convention), linear
// blend skinning (skeleton.h's skinning_transforms) of one joint, determinism and bad input.
#include "geometry/body/body_surface.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "geometry/body/linear_blend_skinning.h"
#include "geometry/body/skeleton.h"
#include "geometry/core/error.h"
#include "geometry/mesh/genus0_check.h"
#include "geometry/mesh/validate_mesh.h"

namespace arapd::geometry {
namespace {

// A 1.75 m stick figure, y up, facing +z, metres. Joints parents first.
struct StickFigure {
  Skeleton skeleton;
  BodySurfaceOptions options;
};

StickFigure stick_figure() {
  StickFigure s;
  auto add = [&s](const std::string& name, const std::string& parent, double x, double y, double z,
                  double r_start, double r_end) {
    Joint j;
    j.name = name;
    j.parent = parent.empty() ? -1 : s.skeleton.find(parent);
    j.offset = Eigen::Vector3d(x, y, z);
    s.skeleton.joints.push_back(j);
    s.options.bones.push_back({r_start, r_end});
  };
  add("pelvis", "", 0, 1.0, 0, 0, 0);
  add("spine", "pelvis", 0, 0.2, 0, 0.13, 0.12);
  add("chest", "spine", 0, 0.25, 0, 0.12, 0.13);
  add("neck", "chest", 0, 0.15, 0, 0.05, 0.045);
  add("head", "neck", 0, 0.08, 0, 0.045, 0.05);
  for (const double side : {1.0, -1.0}) {
    const std::string p = side > 0 ? "l_" : "r_";
    add(p + "shoulder", "chest", side * 0.17, 0.1, 0, 0.06, 0.05);
    add(p + "elbow", p + "shoulder", side * 0.28, 0, 0, 0.045, 0.037);
    add(p + "wrist", p + "elbow", side * 0.25, 0, 0, 0.035, 0.028);
    add(p + "hand", p + "wrist", side * 0.09, 0, 0, 0.03, 0.022);
  }
  for (const double side : {1.0, -1.0}) {
    const std::string p = side > 0 ? "l_" : "r_";
    add(p + "hip", "pelvis", side * 0.1, -0.05, 0, 0.11, 0.075);
    add(p + "knee", p + "hip", 0, -0.42, 0, 0.075, 0.05);
    add(p + "ankle", p + "knee", 0, -0.42, 0, 0.05, 0.038);
    add(p + "toe", p + "ankle", 0, -0.06, 0.14, 0.035, 0.028);
  }
  BodyEllipsoid head;
  head.joint = s.skeleton.find("head");
  head.center = Eigen::Vector3d(0, 0.09, 0.01);
  head.semi_axes = Eigen::Vector3d(0.08, 0.11, 0.095);
  s.options.ellipsoids.push_back(head);
  return s;
}

std::vector<Eigen::Vector3d> rest_positions(const Skeleton& skeleton) {
  std::vector<Eigen::Vector3d> p;
  for (const Joint& j : skeleton.joints) {
    p.push_back(j.parent < 0 ? j.offset : p[j.parent] + j.offset);
  }
  return p;
}

double segment_distance(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                        const Eigen::Vector3d& b) {
  const double l2 = (b - a).squaredNorm();
  const double t = l2 > 0 ? std::clamp((p - a).dot(b - a) / l2, 0.0, 1.0) : 0.0;
  return (p - (a + t * (b - a))).norm();
}

// One body per target vertex count, built once for the whole test program.
const BodySurface& body(Index target) {
  static std::map<Index, BodySurface> cache;
  auto it = cache.find(target);
  if (it == cache.end()) {
    StickFigure s = stick_figure();
    s.options.target_vertices = target;
    const auto start = std::chrono::steady_clock::now();
    BodySurface b = body_surface(s.skeleton, s.options);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::printf("[ timing ] body_surface, %d vertices: %.2f s\n", static_cast<int>(target),
                seconds);
    it = cache.emplace(target, std::move(b)).first;
  }
  return it->second;
}

// Weight of joint j at vertex i (0 when it is not among the influences).
double weight_of(const SkinningWeights& w, Index i, Index j) {
  double sum = 0;
  for (int s = 0; s < 4; ++s) {
    if (w.joint(i, s) == j) sum += w.weight(i, s);
  }
  return sum;
}

void check_closed_genus0_at_target_count(Index target) {
  const BodySurface& b = body(target);
  EXPECT_EQ(b.mesh.V.rows(), target);
  const Genus0Check check = genus0_check(b.mesh.F);
  EXPECT_TRUE(check.ok) << check.reason;
  const MeshReport report = validate_mesh(b.mesh);
  EXPECT_TRUE(report.ok()) << report.summary();
  EXPECT_FALSE(report.has(MeshIssueKind::kDegenerateFace)) << report.summary();
  EXPECT_FALSE(report.has(MeshIssueKind::kIsolatedVertex)) << report.summary();
}

// Every vertex lies within the blend bulge (k / 4 per blend, k = 0.011 m here) and a grid cell
// of the surface of some shape, measured outward: segment distance minus the larger radius, or
// distance to the ellipsoid's centre minus its largest semi-axis.
void check_vertices_stay_on_the_shapes(Index target) {
  const StickFigure s = stick_figure();
  const std::vector<Eigen::Vector3d> p = rest_positions(s.skeleton);
  const BodySurface& b = body(target);
  const BodyEllipsoid& head = s.options.ellipsoids[0];
  const Eigen::Vector3d head_center = p[head.joint] + head.center;
  for (Index i = 0; i < b.mesh.V.rows(); ++i) {
    const Eigen::Vector3d v = b.mesh.V.row(i).transpose();
    double excess = (v - head_center).norm() - head.semi_axes.maxCoeff();
    for (Index j = 0; j < s.skeleton.num_joints(); ++j) {
      const Index parent = s.skeleton.joints[j].parent;
      if (parent < 0) continue;
      const BoneShape& bone = s.options.bones[j];
      excess = std::min(excess, segment_distance(v, p[parent], p[j]) -
                                    std::max(bone.radius_start, bone.radius_end));
    }
    ASSERT_LT(excess, 0.015) << "vertex " << i;
  }
  // And the surface spans the figure.
  const Eigen::RowVector3d lo = b.mesh.V.colwise().minCoeff(), hi = b.mesh.V.colwise().maxCoeff();
  // Top of the head ellipsoid at 1.68 + 0.09 + 0.11, bottom of the toe ball at 0.05 - 0.028.
  EXPECT_NEAR(hi.y() - lo.y(), 1.88 - 0.022, 0.03);
  EXPECT_NEAR(hi.x() - lo.x(), 2 * (0.17 + 0.28 + 0.25 + 0.09 + 0.022), 0.03);
}

void check_weights_are_sparse_normalised_and_non_negative(Index target) {
  const StickFigure s = stick_figure();
  const BodySurface& b = body(target);
  ASSERT_EQ(b.weights.num_vertices(), target);
  EXPECT_NO_THROW(b.weights.check(s.skeleton.num_joints()));
  EXPECT_GE(b.weights.weight.minCoeff(), 0.0);
  EXPECT_LT((b.weights.weight.rowwise().sum().array() - 1).abs().maxCoeff(), 1e-12);
  EXPECT_GE(b.weights.joint.minCoeff(), 0);
  EXPECT_LT(b.weights.joint.maxCoeff(), s.skeleton.num_joints());
}

// Bone l_elbow -> l_wrist (the forearm) is skinned to joint l_elbow.
void check_forearm_middle_follows_the_elbow(Index target) {
  const StickFigure s = stick_figure();
  const std::vector<Eigen::Vector3d> p = rest_positions(s.skeleton);
  const BodySurface& b = body(target);
  const Index elbow = s.skeleton.find("l_elbow"), wrist = s.skeleton.find("l_wrist");
  const Eigen::Vector3d middle = 0.5 * (p[elbow] + p[wrist]);
  Index best = -1;
  double best_d = std::numeric_limits<double>::infinity();
  for (Index i = 0; i < b.mesh.V.rows(); ++i) {
    const double d = (b.mesh.V.row(i).transpose() - middle).norm();
    if (d < best_d) {
      best_d = d;
      best = i;
    }
  }
  ASSERT_LT(best_d, 0.08);
  const double w_elbow = weight_of(b.weights, best, elbow);
  EXPECT_GT(w_elbow, 0.8) << "vertex " << best;
  for (Index j = 0; j < s.skeleton.num_joints(); ++j) {
    if (j != elbow) {
      EXPECT_LT(weight_of(b.weights, best, j), w_elbow);
    }
  }
}

void check_rotating_one_hip_moves_only_that_leg(Index target) {
  const StickFigure s = stick_figure();
  const std::vector<Eigen::Vector3d> p = rest_positions(s.skeleton);
  const BodySurface& b = body(target);
  Pose pose = Pose::rest(s.skeleton.num_joints());
  pose.rotations.row(s.skeleton.find("l_hip")) << 1.0, 0, 0;  // 57 degrees about x: leg forward
  const MatrixX3d posed =
      linear_blend_skinning(b.mesh.V, b.weights, skinning_transforms(s.skeleton, pose));
  const Index l_knee = s.skeleton.find("l_knee"), l_ankle = s.skeleton.find("l_ankle");
  // Nothing of the right leg moves, not even the inner thigh 7 cm from the left one.
  int left_moved = 0, left_count = 0, right_count = 0;
  for (Index i = 0; i < b.mesh.V.rows(); ++i) {
    const Eigen::Vector3d v = b.mesh.V.row(i).transpose();
    const double moved = (posed.row(i) - b.mesh.V.row(i)).norm();
    if (segment_distance(v, p[l_knee], p[l_ankle]) < 0.1) {  // left shin
      ++left_count;
      if (moved > 0.2) ++left_moved;
    }
    if (v.x() < -0.03 && v.y() < 0.8) {  // right leg, below the crotch
      ++right_count;
      EXPECT_LT(moved, 1e-12) << "right-leg vertex " << i;
    }
  }
  EXPECT_GT(left_count, 5);
  EXPECT_GT(right_count, 5);
  EXPECT_EQ(left_moved, left_count);
}

void check_rotating_one_elbow_moves_that_forearm_only(Index target) {
  const StickFigure s = stick_figure();
  const std::vector<Eigen::Vector3d> p = rest_positions(s.skeleton);
  const BodySurface& b = body(target);
  Pose pose = Pose::rest(s.skeleton.num_joints());
  pose.rotations.row(s.skeleton.find("l_elbow")) << 0, 0, 1.2;
  const MatrixX3d posed =
      linear_blend_skinning(b.mesh.V, b.weights, skinning_transforms(s.skeleton, pose));
  const Index hand = s.skeleton.find("l_hand"), wrist = s.skeleton.find("l_wrist");
  for (Index i = 0; i < b.mesh.V.rows(); ++i) {
    const Eigen::Vector3d v = b.mesh.V.row(i).transpose();
    const double moved = (posed.row(i) - b.mesh.V.row(i)).norm();
    if (segment_distance(v, p[wrist], p[hand]) < 0.06) {
      EXPECT_GT(moved, 0.15) << "hand " << i;
    }
    if (v.x() < 0.3) {
      EXPECT_LT(moved, 1e-12) << "vertex " << i << " away from the left arm";
    }
  }
}

// Two tests per size (each ctest case is its own process and builds its body once).
class BodySurfaceSizes : public ::testing::TestWithParam<int> {};

TEST_P(BodySurfaceSizes, MeshIsOneClosedSurfaceOnTheShapes) {
  check_closed_genus0_at_target_count(GetParam());
  check_vertices_stay_on_the_shapes(GetParam());
}

TEST_P(BodySurfaceSizes, WeightsFollowTheBones) {
  check_weights_are_sparse_normalised_and_non_negative(GetParam());
  check_forearm_middle_follows_the_elbow(GetParam());
  check_rotating_one_hip_moves_only_that_leg(GetParam());
  check_rotating_one_elbow_moves_that_forearm_only(GetParam());
}

INSTANTIATE_TEST_SUITE_P(body_surface, BodySurfaceSizes, ::testing::Values(300, 1500, 6890));

TEST(BodySurface, IsDeterministic) {
  StickFigure s = stick_figure();
  s.options.target_vertices = 1500;
  const BodySurface again = body_surface(s.skeleton, s.options);
  const BodySurface& first = body(1500);
  EXPECT_EQ(again.mesh.V, first.mesh.V);
  EXPECT_EQ(again.mesh.F, first.mesh.F);
  EXPECT_EQ(again.weights.joint, first.weights.joint);
  EXPECT_EQ(again.weights.weight, first.weights.weight);
}

TEST(BodySurface, SingleTaperedCapsuleMatchesTheUnionOfBalls) {
  // One bone: the surface is {min_t |x - c(t)| - r(t) = 0}; check it by brute force over t.
  Skeleton skeleton;
  skeleton.joints.push_back({"a", -1, Eigen::Vector3d::Zero()});
  skeleton.joints.push_back({"b", 0, Eigen::Vector3d(0.3, 0.8, -0.2)});
  BodySurfaceOptions options;
  options.bones = {{0, 0}, {0.2, 0.08}};
  options.target_vertices = 2000;
  options.grid_resolution = 120;
  const BodySurface b = body_surface(skeleton, options);
  EXPECT_TRUE(genus0_check(b.mesh.F).ok);
  const Eigen::Vector3d a = Eigen::Vector3d::Zero(), c = skeleton.joints[1].offset;
  const double h = (c.norm() + 0.28 + 0.04) / 115;  // about one grid cell
  double worst = 0;
  for (Index i = 0; i < b.mesh.V.rows(); ++i) {
    double f = std::numeric_limits<double>::infinity();
    for (int t = 0; t <= 2000; ++t) {
      const double u = t / 2000.0;
      f = std::min(
          f, (b.mesh.V.row(i).transpose() - (a + u * (c - a))).norm() - (0.2 + (0.08 - 0.2) * u));
    }
    worst = std::max(worst, std::abs(f));
  }
  EXPECT_LT(worst, 0.5 * h);
  // All weight on the only bone's joint, the root.
  EXPECT_EQ(b.weights.joint.col(0), Eigen::VectorXi::Zero(b.mesh.V.rows()));
  EXPECT_EQ(b.weights.weight.col(0), Eigen::VectorXd::Ones(b.mesh.V.rows()));
}

TEST(BodySurface, DefaultRadiiWork) {
  StickFigure s = stick_figure();
  BodySurfaceOptions options;
  options.target_vertices = 800;
  const BodySurface b = body_surface(s.skeleton, options);
  EXPECT_EQ(b.mesh.V.rows(), 800);
  EXPECT_TRUE(genus0_check(b.mesh.F).ok);
  EXPECT_NO_THROW(b.weights.check(s.skeleton.num_joints()));
}

TEST(BodySurface, RejectsBadInput) {
  const StickFigure s = stick_figure();
  {
    BodySurfaceOptions options = s.options;
    options.bones.pop_back();
    EXPECT_THROW(body_surface(s.skeleton, options), InputError);
  }
  {
    BodySurfaceOptions options = s.options;
    options.bones[3].radius_end = -0.1;
    EXPECT_THROW(body_surface(s.skeleton, options), InputError);
  }
  {
    BodySurfaceOptions options = s.options;
    options.ellipsoids[0].joint = 99;
    EXPECT_THROW(body_surface(s.skeleton, options), InputError);
  }
  {
    BodySurfaceOptions options = s.options;
    options.ellipsoids[0].semi_axes.x() = 0;
    EXPECT_THROW(body_surface(s.skeleton, options), InputError);
  }
  {
    BodySurfaceOptions options = s.options;
    options.target_vertices = 3;
    EXPECT_THROW(body_surface(s.skeleton, options), InputError);
  }
  {
    Skeleton bad = s.skeleton;
    bad.joints[2].parent = 5;  // child before its parent
    EXPECT_THROW(body_surface(bad, s.options), InputError);
  }
  {
    // No volume at all.
    BodySurfaceOptions options;
    options.bones.assign(s.skeleton.joints.size(), BoneShape{0, 0});
    EXPECT_THROW(body_surface(s.skeleton, options), InputError);
  }
  {
    // A head floating 3 m away: two surfaces, not one body.
    BodySurfaceOptions options = s.options;
    options.ellipsoids[0].center = Eigen::Vector3d(3, 0, 0);
    options.target_vertices = 500;
    try {
      body_surface(s.skeleton, options);
      FAIL() << "expected InputError";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("separate surfaces"), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace arapd::geometry
