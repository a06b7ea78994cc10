// Tests of geometry/skeleton: forward kinematics against closed forms, rest positions as prefix
// sums of offsets, skeleton checks, and the axis-angle / Euler helpers (round trips near 0, pi).
#include "geometry/body/skeleton.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <stdexcept>
#include <string>

#include "geometry/core/error.h"

namespace arapd::geometry {
namespace {

// A random tree with parents first, named j0, j1, ...
Skeleton random_skeleton(int num_joints, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Skeleton s;
  for (int j = 0; j < num_joints; ++j) {
    Joint joint;
    joint.name = "j" + std::to_string(j);
    joint.parent = j == 0 ? -1 : std::uniform_int_distribution<int>(0, j - 1)(rng);
    joint.offset = Eigen::Vector3d(u(rng), u(rng), u(rng));
    s.joints.push_back(joint);
  }
  return s;
}

Eigen::Vector3d random_axis_angle(std::mt19937& rng, double max_angle) {
  std::normal_distribution<double> n(0.0, 1.0);
  const Eigen::Vector3d axis = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
  return std::uniform_real_distribution<double>(0.0, max_angle)(rng) * axis;
}

Pose random_pose(int num_joints, std::mt19937& rng) {
  Pose pose = Pose::rest(num_joints);
  for (int j = 0; j < num_joints; ++j) pose.rotations.row(j) = random_axis_angle(rng, 3.0);
  pose.root_translation = random_axis_angle(rng, 2.0);
  return pose;
}

// Planar arm in the xy plane: shoulder at the origin, elbow l1 along x, hand l2 further.
Skeleton two_link_arm(double l1, double l2) {
  Skeleton s;
  s.joints.push_back({"shoulder", -1, Eigen::Vector3d::Zero()});
  s.joints.push_back({"elbow", 0, Eigen::Vector3d(l1, 0.0, 0.0)});
  s.joints.push_back({"hand", 1, Eigen::Vector3d(l2, 0.0, 0.0)});
  return s;
}

TEST(Skeleton, RestPoseGivesPrefixSumsOfOffsets) {
  std::mt19937 rng(1);
  for (int J : {1, 2, 7, 40}) {
    const Skeleton s = random_skeleton(J, rng);
    s.check();
    const auto G = forward_kinematics(s, Pose::rest(J));
    const MatrixX3d X = rest_joint_positions(s);
    ASSERT_EQ(static_cast<int>(G.size()), J);
    for (int j = 0; j < J; ++j) {
      // Walk up the chain: the sum of offsets from the root to j.
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      for (Index k = j; k >= 0; k = s.joints[k].parent) sum += s.joints[k].offset;
      EXPECT_LT((G[j].translation() - sum).norm(), 1e-12) << "J=" << J << " joint " << j;
      EXPECT_LT((X.row(j).transpose() - sum).norm(), 1e-12);
      EXPECT_LT((G[j].linear() - Eigen::Matrix3d::Identity()).norm(), 1e-15);
    }
  }
}

TEST(Skeleton, TwoLinkPlanarArmMatchesClosedForm) {
  const double l1 = 0.7, l2 = 0.45;
  const Skeleton arm = two_link_arm(l1, l2);
  for (double a : {0.0, 0.3, -1.2, 2.9, 4.0}) {
    for (double b : {0.0, 0.5, -2.2, 3.1}) {
      Pose pose = Pose::rest(3);
      pose.rotations.row(0) << 0.0, 0.0, a;  // about z: stays in the xy plane
      pose.rotations.row(1) << 0.0, 0.0, b;
      const auto G = forward_kinematics(arm, pose);
      const Eigen::Vector3d elbow(l1 * std::cos(a), l1 * std::sin(a), 0.0);
      const Eigen::Vector3d hand =
          elbow + Eigen::Vector3d(l2 * std::cos(a + b), l2 * std::sin(a + b), 0.0);
      EXPECT_LT((G[1].translation() - elbow).norm(), 1e-12) << a << " " << b;
      EXPECT_LT((G[2].translation() - hand).norm(), 1e-12) << a << " " << b;
      // The hand frame is turned by a + b.
      const Eigen::Matrix3d Rab = Eigen::AngleAxisd(a + b, Eigen::Vector3d::UnitZ()).matrix();
      EXPECT_LT((G[2].linear() - Rab).norm(), 1e-12);
    }
  }
}

TEST(Skeleton, RootTranslationMovesEveryJointRigidly) {
  std::mt19937 rng(2);
  const Skeleton s = random_skeleton(9, rng);
  Pose pose = random_pose(9, rng);
  const auto G0 = forward_kinematics(s, pose);
  const Eigen::Vector3d t(0.3, -2.0, 5.0);
  pose.root_translation += t;
  const auto G1 = forward_kinematics(s, pose);
  for (int j = 0; j < 9; ++j) {
    EXPECT_LT((G1[j].translation() - G0[j].translation() - t).norm(), 1e-12);
    EXPECT_LT((G1[j].linear() - G0[j].linear()).norm(), 1e-14);
  }
}

TEST(Skeleton, JointTranslationsDisplaceOffsets) {
  std::mt19937 rng(3);
  Skeleton s = random_skeleton(6, rng);
  const Pose pose = random_pose(6, rng);
  Pose displaced = pose;
  displaced.joint_translations.setZero(6, 3);
  displaced.joint_translations.row(4) << 0.1, 0.2, -0.3;
  displaced.joint_translations.row(0) << 1.0, 0.0, 0.0;
  // Same as moving the offsets themselves.
  Skeleton moved = s;
  moved.joints[4].offset += Eigen::Vector3d(0.1, 0.2, -0.3);
  moved.joints[0].offset += Eigen::Vector3d(1.0, 0.0, 0.0);
  const auto G = forward_kinematics(s, displaced);
  const auto H = forward_kinematics(moved, pose);
  for (int j = 0; j < 6; ++j) EXPECT_LT((G[j].matrix() - H[j].matrix()).norm(), 1e-12);

  displaced.joint_translations.setZero(5, 3);
  EXPECT_THROW(forward_kinematics(s, displaced), InputError);
}

TEST(Skeleton, SkinningTransformsAreIdentityAtRestAndCarryJoints) {
  std::mt19937 rng(4);
  const Skeleton s = random_skeleton(12, rng);
  for (const auto& A : skinning_transforms(s, Pose::rest(12))) {
    EXPECT_LT((A.matrix() - Eigen::Matrix4d::Identity()).norm(), 1e-12);
  }
  const Pose pose = random_pose(12, rng);
  const auto A = skinning_transforms(s, pose);
  const auto G = forward_kinematics(s, pose);
  const MatrixX3d X = rest_joint_positions(s);
  for (int j = 0; j < 12; ++j) {
    // A_j takes the rest joint position to the posed one.
    EXPECT_LT((A[j] * Eigen::Vector3d(X.row(j)) - G[j].translation()).norm(), 1e-12);
  }
}

TEST(Skeleton, ForwardKinematicsRejectsWrongPoseSize) {
  const Skeleton arm = two_link_arm(1.0, 1.0);
  EXPECT_THROW(forward_kinematics(arm, Pose::rest(2)), InputError);
  EXPECT_THROW(forward_kinematics(arm, Pose::rest(4)), InputError);
  Skeleton bad = arm;
  bad.joints[1].parent = 2;  // child before parent
  EXPECT_THROW(forward_kinematics(bad, Pose::rest(3)), InputError);
}

TEST(Skeleton, FindAndCheck) {
  const Skeleton arm = two_link_arm(1.0, 1.0);
  EXPECT_EQ(arm.find("shoulder"), 0);
  EXPECT_EQ(arm.find("hand"), 2);
  EXPECT_EQ(arm.find("knee"), -1);
  EXPECT_NO_THROW(arm.check());

  EXPECT_THROW(Skeleton{}.check(), InputError);
  const auto expect_rejected = [&](auto edit, const std::string& fragment) {
    Skeleton s = arm;
    edit(s);
    try {
      s.check();
      ADD_FAILURE() << "accepted a skeleton with " << fragment;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  expect_rejected([](Skeleton& s) { s.joints[2].name = "elbow"; }, "same name");
  expect_rejected([](Skeleton& s) { s.joints[1].name.clear(); }, "empty name");
  expect_rejected([](Skeleton& s) { s.joints[1].parent = -1; }, "parents first");
  expect_rejected([](Skeleton& s) { s.joints[1].parent = 1; }, "parents first");
  expect_rejected([](Skeleton& s) { s.joints[0].parent = 1; }, "root");
  expect_rejected([](Skeleton& s) { s.joints[2].offset.y() = std::nan(""); }, "non-finite");
}

TEST(AxisAngle, RotationIsOrthonormalAndMatchesEigen) {
  std::mt19937 rng(5);
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::Vector3d w = random_axis_angle(rng, 10.0);
    const Eigen::Matrix3d R = rotation_from_axis_angle(w);
    EXPECT_LT((R.transpose() * R - Eigen::Matrix3d::Identity()).norm(), 1e-14);
    EXPECT_NEAR(R.determinant(), 1.0, 1e-14);
    const Eigen::Matrix3d expected = Eigen::AngleAxisd(w.norm(), w.normalized()).matrix();
    EXPECT_LT((R - expected).norm(), 1e-14);
    EXPECT_LT((R * w - w).norm(), 1e-13);  // the axis is fixed
  }
  EXPECT_EQ(rotation_from_axis_angle(Eigen::Vector3d::Zero()), Eigen::Matrix3d::Identity());
}

TEST(AxisAngle, RoundTripIncludingNearZeroAndPi) {
  std::mt19937 rng(6);
  const double pi = M_PI;
  std::vector<double> angles = {0.0,       1e-300,    1e-12,     1e-8,      1e-5, 1e-4,
                                2e-4,      0.5,       1.0,       pi / 2,    2.0,  pi - 1e-2,
                                pi - 1e-5, pi - 1e-7, pi - 1e-9, pi - 1e-12};
  for (int k = 0; k < 100; ++k) angles.push_back(std::uniform_real_distribution<>(0, pi)(rng));
  for (double angle : angles) {
    for (int trial = 0; trial < 10; ++trial) {
      const Eigen::Vector3d w = angle * random_axis_angle(rng, 1.0).normalized();
      const Eigen::Vector3d back = axis_angle_from_rotation(rotation_from_axis_angle(w));
      // Relative accuracy near 0, absolute elsewhere.
      EXPECT_LE((back - w).norm(), 1e-12 * std::max(angle, 1e-3)) << "angle " << angle;
    }
  }
}

TEST(AxisAngle, AtAndBeyondPiGivesTheSameRotation) {
  std::mt19937 rng(7);
  for (double angle : {M_PI, M_PI + 1e-9, 4.0, 2 * M_PI - 1e-6, 2 * M_PI, 7.5}) {
    for (int trial = 0; trial < 10; ++trial) {
      const Eigen::Vector3d w = angle * random_axis_angle(rng, 1.0).normalized();
      const Eigen::Matrix3d R = rotation_from_axis_angle(w);
      const Eigen::Vector3d back = axis_angle_from_rotation(R);
      EXPECT_LE(back.norm(), M_PI + 1e-12);
      EXPECT_LT((rotation_from_axis_angle(back) - R).norm(), 1e-12) << "angle " << angle;
    }
  }
  // Exactly pi about the coordinate axes (the antisymmetric part is exactly zero).
  for (int axis = 0; axis < 3; ++axis) {
    const Eigen::Matrix3d R = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::Unit(axis)).matrix();
    const Eigen::Vector3d back = axis_angle_from_rotation(R);
    EXPECT_NEAR(back.norm(), M_PI, 1e-12);
    EXPECT_NEAR(std::abs(back[axis]), M_PI, 1e-12);
  }
}

TEST(Euler, ComposesInTheOrderGiven) {
  const double q = M_PI / 2;
  // ZXY with z = x = 90 degrees: Rz(Rx(y)) = Rz(z) = z. Reversed order XZY: Rx(Rz(y)) = -x.
  const Eigen::Vector3d y = Eigen::Vector3d::UnitY();
  EXPECT_LT((rotation_from_euler("ZXY", {q, q, 0.0}) * y - Eigen::Vector3d::UnitZ()).norm(), 1e-15);
  EXPECT_LT((rotation_from_euler("XZY", {q, q, 0.0}) * y + Eigen::Vector3d::UnitX()).norm(), 1e-15);
  // The product of the single-axis rotations, left to right.
  for (const char* order : {"XYZ", "ZXY", "YZX", "ZYX", "ZXZ"}) {
    const Eigen::Vector3d a(0.3, -1.1, 2.0);
    Eigen::Matrix3d expected = Eigen::Matrix3d::Identity();
    for (int k = 0; k < 3; ++k) {
      expected = expected * rotation_from_axis_angle(a[k] * Eigen::Vector3d::Unit(order[k] - 'X'));
    }
    EXPECT_LT((rotation_from_euler(order, a) - expected).norm(), 1e-14) << order;
  }
  EXPECT_THROW(rotation_from_euler("XY", {0, 0, 0}), std::invalid_argument);
  EXPECT_THROW(rotation_from_euler("XYW", {0, 0, 0}), std::invalid_argument);
  EXPECT_THROW(rotation_from_euler("xyz", {0, 0, 0}), std::invalid_argument);
}

}  // namespace
}  // namespace arapd::geometry
