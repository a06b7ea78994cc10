// Tests of geometry/linear_blend_skinning: identity and rigid transforms, blends of two
// transforms, posing with skeleton transforms, and rejection of bad weights.
#include "geometry/body/linear_blend_skinning.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <string>

#include "geometry/body/skeleton.h"
#include "geometry/core/error.h"

namespace arapd::geometry {
namespace {

MatrixX3d random_points(Eigen::Index n, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  MatrixX3d X(n, 3);
  for (Eigen::Index i = 0; i < n; ++i) X.row(i) << u(rng), u(rng), u(rng);
  return X;
}

// Random normalized weights over up to four distinct joints of num_joints, some slots unused.
SkinningWeights random_weights(Eigen::Index n, Index num_joints, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::uniform_int_distribution<Index> pick(0, num_joints - 1);
  SkinningWeights w;
  w.joint.resize(n, 4);
  w.weight.resize(n, 4);
  for (Eigen::Index i = 0; i < n; ++i) {
    double sum = 0.0;
    for (int s = 0; s < 4; ++s) {
      w.joint(i, s) = pick(rng);
      w.weight(i, s) = (s > 0 && u(rng) < 0.3) ? 0.0 : u(rng) + 1e-3;
      sum += w.weight(i, s);
    }
    w.weight.row(i) /= sum;
  }
  return w;
}

Eigen::Affine3d random_affine(std::mt19937& rng, bool rigid) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Affine3d A = Eigen::Affine3d::Identity();
  A.linear() =
      Eigen::AngleAxisd(n(rng), Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized()).matrix();
  if (!rigid) A.linear() *= Eigen::Vector3d(1.2, 0.8, 1.5).asDiagonal();
  A.translation() << n(rng), n(rng), n(rng);
  return A;
}

MatrixX3d apply(const Eigen::Affine3d& A, const MatrixX3d& X) {
  MatrixX3d Y(X.rows(), 3);
  for (Eigen::Index i = 0; i < X.rows(); ++i)
    Y.row(i) = (A * Eigen::Vector3d(X.row(i))).transpose();
  return Y;
}

TEST(LinearBlendSkinning, IdentityTransformsReturnTheTemplate) {
  std::mt19937 rng(1);
  for (Eigen::Index n : {0, 1, 7, 1000, 5003}) {
    const MatrixX3d rest = random_points(n, rng);
    const SkinningWeights w = random_weights(n, 5, rng);
    const std::vector<Eigen::Affine3d> I(5, Eigen::Affine3d::Identity());
    const MatrixX3d out = linear_blend_skinning(rest, w, I);
    ASSERT_EQ(out.rows(), n);
    EXPECT_LE((out - rest).norm(), 1e-12) << n;
  }
}

TEST(LinearBlendSkinning, OneRigidTransformMovesTheTemplateRigidly) {
  std::mt19937 rng(2);
  for (Eigen::Index n : {1, 7, 1000}) {
    const MatrixX3d rest = random_points(n, rng);
    const SkinningWeights w = random_weights(n, 9, rng);
    const Eigen::Affine3d A = random_affine(rng, true);
    const MatrixX3d out = linear_blend_skinning(rest, w, std::vector<Eigen::Affine3d>(9, A));
    EXPECT_LT((out - apply(A, rest)).cwiseAbs().maxCoeff(), 1e-12) << n;
    // Distances are kept.
    EXPECT_NEAR((out.row(0) - out.row(n - 1)).norm(), (rest.row(0) - rest.row(n - 1)).norm(),
                1e-12);
  }
}

TEST(LinearBlendSkinning, HalfAndHalfGivesTheAverage) {
  std::mt19937 rng(3);
  const Eigen::Index n = 1000;
  const MatrixX3d rest = random_points(n, rng);
  const std::vector<Eigen::Affine3d> A = {random_affine(rng, true), random_affine(rng, false),
                                          random_affine(rng, true)};
  SkinningWeights w;
  w.joint.resize(n, 4);
  w.weight.resize(n, 4);
  for (Eigen::Index i = 0; i < n; ++i) {
    // Slot order and unused slots must not matter.
    if (i % 2 == 0) {
      w.joint.row(i) << 0, 1, 2, 2;
      w.weight.row(i) << 0.5, 0.5, 0.0, 0.0;
    } else {
      w.joint.row(i) << 2, 1, 1, 0;
      w.weight.row(i) << 0.0, 0.25, 0.25, 0.5;
    }
  }
  const MatrixX3d out = linear_blend_skinning(rest, w, A);
  const MatrixX3d expected = 0.5 * (apply(A[0], rest) + apply(A[1], rest));
  EXPECT_LT((out - expected).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(LinearBlendSkinning, PosesWithSkeletonTransforms) {
  // Points on the forearm of a planar two-link arm, weighted fully to the elbow, follow the
  // closed form of the bent arm.
  Skeleton arm;
  arm.joints.push_back({"shoulder", -1, Eigen::Vector3d::Zero()});
  arm.joints.push_back({"elbow", 0, Eigen::Vector3d(1.0, 0.0, 0.0)});
  arm.joints.push_back({"hand", 1, Eigen::Vector3d(0.5, 0.0, 0.0)});
  const double a = 0.4, b = 1.1;
  Pose pose = Pose::rest(3);
  pose.rotations.row(0) << 0, 0, a;
  pose.rotations.row(1) << 0, 0, b;
  const Eigen::Index n = 11;
  MatrixX3d rest(n, 3);
  SkinningWeights w;
  w.joint.setConstant(n, 4, 1);
  w.weight.setZero(n, 4);
  w.weight.col(0).setOnes();
  for (Eigen::Index i = 0; i < n; ++i) rest.row(i) << 1.0 + 0.05 * static_cast<double>(i), 0, 0;
  const MatrixX3d out = linear_blend_skinning(rest, w, skinning_transforms(arm, pose));
  for (Eigen::Index i = 0; i < n; ++i) {
    const double d = 0.05 * static_cast<double>(i);
    const Eigen::Vector3d expected(std::cos(a) + d * std::cos(a + b),
                                   std::sin(a) + d * std::sin(a + b), 0.0);
    EXPECT_LT((out.row(i).transpose() - expected).norm(), 1e-12) << i;
  }
}

TEST(SkinningWeights, CheckRejectsBadWeights) {
  std::mt19937 rng(4);
  const SkinningWeights good = random_weights(20, 6, rng);
  EXPECT_NO_THROW(good.check(6));
  EXPECT_THROW(good.check(0), InputError);
  const auto expect_rejected = [&](auto edit, Index num_joints, const std::string& fragment) {
    SkinningWeights w = good;
    edit(w);
    try {
      w.check(num_joints);
      ADD_FAILURE() << "accepted weights with " << fragment;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  expect_rejected([](SkinningWeights& w) { w.weight.conservativeResize(19, 4); }, 6, "rows");
  expect_rejected([](SkinningWeights& w) { w.joint(3, 2) = 6; }, 6, "vertex 3 slot 2");
  expect_rejected([](SkinningWeights& w) { w.joint(5, 0) = -1; }, 6, "vertex 5 slot 0");
  expect_rejected([](SkinningWeights&) {}, 3, "expected a joint in [0, 3)");
  expect_rejected([](SkinningWeights& w) { w.weight(7, 1) = std::nan(""); }, 6, "vertex 7");
  expect_rejected(
      [](SkinningWeights& w) { w.weight(8, 3) = std::numeric_limits<double>::infinity(); }, 6,
      "finite");
  expect_rejected([](SkinningWeights& w) { w.weight.row(9) << 1.5, -0.5, 0.0, 0.0; }, 6, ">= 0");
  expect_rejected([](SkinningWeights& w) { w.weight(10, 0) += 1e-6; }, 6, "sum");
  // Within 1e-9 is accepted.
  SkinningWeights nearly = good;
  nearly.weight(11, 0) += 1e-11;
  EXPECT_NO_THROW(nearly.check(6));
}

TEST(LinearBlendSkinning, RejectsMismatchedInput) {
  std::mt19937 rng(5);
  const MatrixX3d rest = random_points(10, rng);
  const SkinningWeights w = random_weights(10, 4, rng);
  const std::vector<Eigen::Affine3d> I4(4, Eigen::Affine3d::Identity());
  EXPECT_THROW(linear_blend_skinning(random_points(9, rng), w, I4), InputError);
  // Fewer transforms than the joints the weights name.
  SkinningWeights uses_3 = w;
  uses_3.joint(0, 0) = 3;
  uses_3.weight.row(0) << 1, 0, 0, 0;
  EXPECT_THROW(linear_blend_skinning(rest, uses_3, std::vector<Eigen::Affine3d>(3)), InputError);
  EXPECT_NO_THROW(linear_blend_skinning(rest, uses_3, I4));
}

}  // namespace
}  // namespace arapd::geometry
