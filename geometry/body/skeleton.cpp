#include "geometry/body/skeleton.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <unordered_map>

#include "geometry/core/error.h"

namespace arapd::geometry {
namespace {

Eigen::Matrix3d cross_matrix(const Eigen::Vector3d& w) {
  Eigen::Matrix3d K;
  K << 0.0, -w.z(), w.y(), w.z(), 0.0, -w.x(), -w.y(), w.x(), 0.0;
  return K;
}

}  // namespace

Index Skeleton::find(const std::string& name) const {
  for (Index j = 0; j < num_joints(); ++j) {
    if (joints[j].name == name) return j;
  }
  return -1;
}

void Skeleton::check() const {
  if (joints.empty()) throw InputError("Skeleton: has no joints, expected at least a root");
  std::unordered_map<std::string, Index> seen;
  for (Index j = 0; j < num_joints(); ++j) {
    const Joint& joint = joints[j];
    const std::string where = "Skeleton: joint " + std::to_string(j) + " ('" + joint.name + "')";
    if (joint.name.empty()) throw InputError(where + " has an empty name");
    const auto [it, inserted] = seen.emplace(joint.name, j);
    if (!inserted) {
      throw InputError(where + " has the same name as joint " + std::to_string(it->second) +
                       ", expected unique names");
    }
    if (j == 0 && joint.parent != -1) {
      throw InputError(where + " has parent " + std::to_string(joint.parent) +
                       ", expected -1 (joint 0 is the root)");
    }
    if (j > 0 && (joint.parent < 0 || joint.parent >= j)) {
      throw InputError(where + " has parent " + std::to_string(joint.parent) +
                       ", expected a joint in [0, " + std::to_string(j) +
                       ") (one root, parents first)");
    }
    if (!joint.offset.allFinite()) throw InputError(where + " has a non-finite offset");
  }
}

Pose Pose::rest(Index num_joints) {
  Pose pose;
  pose.rotations.setZero(num_joints, 3);
  return pose;
}

std::vector<Eigen::Isometry3d> forward_kinematics(const Skeleton& skeleton, const Pose& pose) {
  const Index J = skeleton.num_joints();
  if (pose.rotations.rows() != J) {
    throw InputError("forward_kinematics: pose.rotations has " +
                     std::to_string(pose.rotations.rows()) + " rows, expected one per joint (" +
                     std::to_string(J) + ")");
  }
  const bool has_t = pose.joint_translations.rows() != 0;
  if (has_t && pose.joint_translations.rows() != J) {
    throw InputError("forward_kinematics: pose.joint_translations has " +
                     std::to_string(pose.joint_translations.rows()) + " rows, expected 0 or " +
                     std::to_string(J));
  }
  std::vector<Eigen::Isometry3d> G(static_cast<std::size_t>(J));
  for (Index j = 0; j < J; ++j) {
    const Index p = skeleton.joints[j].parent;
    if (p >= j || (p < 0 && j != 0)) {
      throw InputError("forward_kinematics: joint " + std::to_string(j) + " has parent " +
                       std::to_string(p) + ", expected an earlier joint (parents first)");
    }
    Eigen::Vector3d t = skeleton.joints[j].offset;
    if (j == 0) t += pose.root_translation;
    if (has_t) t += pose.joint_translations.row(j).transpose();
    Eigen::Isometry3d local = Eigen::Isometry3d::Identity();
    local.linear() = rotation_from_axis_angle(pose.rotations.row(j).transpose());
    local.translation() = t;
    G[j] = p < 0 ? local : G[p] * local;
  }
  return G;
}

MatrixX3d rest_joint_positions(const Skeleton& skeleton) {
  const Index J = skeleton.num_joints();
  MatrixX3d X(J, 3);
  for (Index j = 0; j < J; ++j) {
    const Index p = skeleton.joints[j].parent;
    if (p >= j || (p < 0 && j != 0)) {
      throw InputError("rest_joint_positions: joint " + std::to_string(j) + " has parent " +
                       std::to_string(p) + ", expected an earlier joint (parents first)");
    }
    X.row(j) = skeleton.joints[j].offset.transpose();
    if (p >= 0) X.row(j) += X.row(p);
  }
  return X;
}

std::vector<Eigen::Affine3d> skinning_transforms(const Skeleton& skeleton, const Pose& pose) {
  const std::vector<Eigen::Isometry3d> G = forward_kinematics(skeleton, pose);
  const MatrixX3d X = rest_joint_positions(skeleton);
  std::vector<Eigen::Affine3d> A(G.size());
  // G_j(rest) is the pure translation to the rest joint position (rest rotations are identity).
  for (std::size_t j = 0; j < G.size(); ++j) {
    A[j] = Eigen::Affine3d(G[j].matrix()) *
           Eigen::Translation3d(-X.row(static_cast<Eigen::Index>(j)).transpose());
  }
  return A;
}

Eigen::Matrix3d rotation_from_axis_angle(const Eigen::Vector3d& w) {
  // Rodrigues: R = I + a [w]x + b [w]x^2 with a = sin(t)/t, b = (1 - cos t)/t^2; Taylor
  // series below t = 1e-4, where the closed forms lose digits (the next terms are < 1e-17).
  const double t2 = w.squaredNorm();
  const double t = std::sqrt(t2);
  double a, b;
  if (t < 1e-4) {
    a = 1.0 - t2 / 6.0 + t2 * t2 / 120.0;
    b = 0.5 - t2 / 24.0 + t2 * t2 / 720.0;
  } else {
    a = std::sin(t) / t;
    b = (1.0 - std::cos(t)) / t2;
  }
  const Eigen::Matrix3d K = cross_matrix(w);
  return Eigen::Matrix3d::Identity() + a * K + b * (K * K);
}

Eigen::Vector3d axis_angle_from_rotation(const Eigen::Matrix3d& R) {
  // v = vee(R - R^T) / 2 = sin(t) n and c = (trace R - 1) / 2 = cos(t): atan2 gives t accurately
  // everywhere. For t <= pi/2 the axis comes from v. Near pi, v vanishes, so the axis comes from
  // the symmetric part instead, (R + R^T) / 2 - c I = (1 - c) n n^T, with its sign taken from v.
  const Eigen::Vector3d v(0.5 * (R(2, 1) - R(1, 2)), 0.5 * (R(0, 2) - R(2, 0)),
                          0.5 * (R(1, 0) - R(0, 1)));
  const double s = v.norm();
  const double c = std::clamp(0.5 * (R.trace() - 1.0), -1.0, 1.0);
  const double t = std::atan2(s, c);
  if (c >= 0.0) {
    if (s == 0.0) return Eigen::Vector3d::Zero();
    return (t / s) * v;  // t / s -> 1 as t -> 0, no cancellation
  }
  const Eigen::Matrix3d S = 0.5 * (R + R.transpose()) - c * Eigen::Matrix3d::Identity();
  Eigen::Index k = 0;
  S.diagonal().maxCoeff(&k);
  Eigen::Vector3d n = S.col(k).normalized();
  if (n.dot(v) < 0.0) n = -n;
  return t * n;
}

Eigen::Matrix3d rotation_from_euler(const std::string& order, const Eigen::Vector3d& angles) {
  if (order.size() != 3) {
    throw std::invalid_argument("rotation_from_euler: order '" + order +
                                "' should be three letters of X, Y, Z");
  }
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  for (int k = 0; k < 3; ++k) {
    const char a = order[static_cast<std::size_t>(k)];
    if (a != 'X' && a != 'Y' && a != 'Z') {
      throw std::invalid_argument("rotation_from_euler: order '" + order +
                                  "' should be three letters of X, Y, Z");
    }
    R = R * Eigen::AngleAxisd(angles[k], Eigen::Vector3d::Unit(a - 'X')).toRotationMatrix();
  }
  return R;
}

}  // namespace arapd::geometry
