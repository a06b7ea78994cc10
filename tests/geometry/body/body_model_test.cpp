// Tests of the parametric body model: beta = 0 in the rest pose is the template, and each kind
// of shape parameter and a joint rotation move the vertices as the closed form says.
#include <gtest/gtest.h>

#include <cmath>

#include "geometry/body/body_model.h"
#include "geometry/core/error.h"

namespace arapd::geometry {
namespace {

// A two-bone chain along x (root at 0, joint 1 at x = 1, leaf joint 2 at x = 2) with points
// along it: x < 1 follows joint 0, the rest joint 1.
BodyModel chain() {
  BodyModel m;
  m.skeleton.joints = {{"root", -1, {0, 0, 0}}, {"elbow", 0, {1, 0, 0}}, {"tip", 1, {1, 0, 0}}};
  const int n = 9;
  m.mesh.V.resize(n, 3);
  for (int i = 0; i < n; ++i)
    m.mesh.V.row(i) << 0.1 + 0.22 * i, 0.1 * std::cos(i), 0.1 * std::sin(i);
  m.mesh.F.resize(n - 2, 3);
  for (int i = 0; i + 2 < n; ++i) m.mesh.F.row(i) << i, i + 1, i + 2;
  m.weights.joint.setZero(n, 4);
  m.weights.weight.setZero(n, 4);
  for (int i = 0; i < n; ++i) {
    m.weights.joint(i, 0) = m.mesh.V(i, 0) < 1.0 ? 0 : 1;
    m.weights.weight(i, 0) = 1.0;
  }
  m.parameters = {{"scale", {}, {}, true, 0.1},
                  {"upper_length", {0}, {}, false, 0.2},
                  {"lower_girth", {}, {1}, false, 0.3}};
  m.check();
  return m;
}

TEST(BodyModel, RestPoseZeroShapeIsTemplate) {
  const BodyModel m = chain();
  const MatrixX3d V = pose_body(m, Pose::rest(3), Eigen::VectorXd::Zero(3));
  EXPECT_LT((V - m.mesh.V).cwiseAbs().maxCoeff(), 1e-14);
}

TEST(BodyModel, OverallScaleScalesAboutOrigin) {
  const BodyModel m = chain();
  const MatrixX3d V = pose_body(m, Pose::rest(3), Eigen::Vector3d(1.5, 0, 0));
  EXPECT_LT((V - std::exp(0.15) * m.mesh.V).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(BodyModel, BoneLengthStretchesItsBoneAndCarriesTheChildren) {
  const BodyModel m = chain();
  const double L = std::exp(0.2 * 2.0);
  const MatrixX3d V = pose_body(m, Pose::rest(3), Eigen::Vector3d(0, 2.0, 0));
  for (Eigen::Index i = 0; i < V.rows(); ++i) {
    const Eigen::RowVector3d v = m.mesh.V.row(i);
    // upper bone: x scales about the root, girth unchanged; lower bone: shifted by (L - 1)
    const Eigen::RowVector3d want =
        v(0) < 1.0 ? Eigen::RowVector3d(L * v(0), v(1), v(2)) : v + Eigen::RowVector3d(L - 1, 0, 0);
    EXPECT_LT((V.row(i) - want).norm(), 1e-12) << i;
  }
  const Skeleton s = shaped_skeleton(m, Eigen::Vector3d(0, 2.0, 0));
  const auto G = forward_kinematics(s, Pose::rest(3));
  EXPECT_NEAR(G[2].translation().x(), L + 1.0, 1e-12);
}

TEST(BodyModel, GirthScalesAcrossTheBoneOnly) {
  const BodyModel m = chain();
  const double g = std::exp(0.3 * -1.0);
  const MatrixX3d V = pose_body(m, Pose::rest(3), Eigen::Vector3d(0, 0, -1.0));
  for (Eigen::Index i = 0; i < V.rows(); ++i) {
    const Eigen::RowVector3d v = m.mesh.V.row(i);
    // joint 1 has one child (along x): across-bone coordinates scale, x stays
    const Eigen::RowVector3d want = v(0) < 1.0 ? v : Eigen::RowVector3d(v(0), g * v(1), g * v(2));
    EXPECT_LT((V.row(i) - want).norm(), 1e-12) << i;
  }
}

TEST(BodyModel, JointRotationMovesItsLimb) {
  const BodyModel m = chain();
  Pose pose = Pose::rest(3);
  pose.rotations.row(1) << 0, 0, M_PI / 2;  // 90 degrees about z at the elbow
  pose.root_translation << 0, 0, 5;
  const MatrixX3d V = pose_body(m, pose, Eigen::VectorXd::Zero(3));
  for (Eigen::Index i = 0; i < V.rows(); ++i) {
    const Eigen::RowVector3d v = m.mesh.V.row(i);
    Eigen::RowVector3d want = v;
    if (v(0) >= 1.0) want = Eigen::RowVector3d(1.0 - v(1), v(0) - 1.0, v(2));
    want(2) += 5;
    EXPECT_LT((V.row(i) - want).norm(), 1e-12) << i;
  }
}

TEST(BodyModel, RejectsWrongSizes) {
  BodyModel m = chain();
  EXPECT_THROW(pose_body(m, Pose::rest(3), Eigen::VectorXd::Zero(2)), InputError);
  EXPECT_THROW(pose_body(m, Pose::rest(2), Eigen::VectorXd::Zero(3)), InputError);
  m.parameters[1].length = {7};
  EXPECT_THROW(m.check(), InputError);
}

}  // namespace
}  // namespace arapd::geometry
