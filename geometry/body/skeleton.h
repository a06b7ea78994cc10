#pragma once
// A joint tree with rest offsets, posed by per-joint rotations: the kinematic part of the rigged
// body models that stand in for SMPL/SMAL (DESIGN.md section 4; paper section "Experimental
// Setup": metric e_t fits such a model back to every generated shape).
//
// Conventions: joints are stored parents first (parent[j] < j, the root is joint 0 and has
// parent -1; there is exactly one root). Joint j's frame is its parent's frame translated by
// offset[j] (the rest offset, in the parent's frame, in the collection's units) and rotated by
// the joint's local rotation. In the rest pose every local rotation is the identity, so rest
// joint positions are sums of offsets along the chain from the root. Rotations act on column
// vectors (x' = R x); all angles are radians.

#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "geometry/core/types.h"

namespace arapd::geometry {

struct Joint {
  std::string name;
  Index parent = -1;                                 // -1 for the root
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();  // rest offset from the parent joint
};

struct Skeleton {
  std::vector<Joint> joints;  // parents first

  Index num_joints() const { return static_cast<Index>(joints.size()); }
  // Index of the joint with this name, -1 when there is none.
  Index find(const std::string& name) const;
  // Throws InputError unless there is at least one joint, joint 0 is the only root, parents
  // come first, names are non-empty and unique and offsets are finite.
  void check() const;
};

// Per-joint local rotations as axis-angle vectors (J by 3, radians; angle = norm) plus a
// translation of the root (units of the offsets). The zero pose is the rest pose.
struct Pose {
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> rotations;
  // Added to the root's offset: the root sits at offset[0] + root_translation.
  Eigen::Vector3d root_translation = Eigen::Vector3d::Zero();
  // Empty (the usual case), or J by 3 displacements added to every joint's rest offset, for
  // motion data that translates non-root joints (BVH position channels below the root). Row 0
  // adds to root_translation.
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> joint_translations;

  static Pose rest(Index num_joints);
};

// World transforms G_j = G_parent(j) * Translation(offset_j + t_j) * Rotation(pose_j), with
// G_parent(root) = identity, t_root = root_translation (+ joint_translations row 0) and t_j =
// joint_translations row j (0 when empty). Returns one rigid transform per joint; the joint's
// world position is G_j.translation().
// Throws InputError when pose.rotations has a row count other than skeleton.num_joints(), when
// joint_translations is neither empty nor J by 3, or when a parent does not come first.
std::vector<Eigen::Isometry3d> forward_kinematics(const Skeleton& skeleton, const Pose& pose);

// Rest joint positions (J by 3): prefix sums of the offsets along each chain from the root.
MatrixX3d rest_joint_positions(const Skeleton& skeleton);

// Per-joint skinning transforms A_j = G_j(pose) * G_j(rest)^-1 (the input of
// linear_blend_skinning): they move a template in the rest pose into the pose.
std::vector<Eigen::Affine3d> skinning_transforms(const Skeleton& skeleton, const Pose& pose);

// Rotation matrix exp([w]x) of an axis-angle vector w (radians, angle = |w|). Exact to rounding
// for every angle, including |w| -> 0.
Eigen::Matrix3d rotation_from_axis_angle(const Eigen::Vector3d& w);

// The axis-angle vector w with |w| in [0, pi] whose rotation is R (a rotation matrix). Accurate
// near 0 and near pi (at exactly pi either of the two equivalent vectors may come back).
Eigen::Vector3d axis_angle_from_rotation(const Eigen::Matrix3d& R);

// Rotation of intrinsic Euler angles: R = R_{order[0]}(angles[0]) * R_{order[1]}(angles[1]) *
// R_{order[2]}(angles[2]), where order is three letters of X, Y, Z (e.g. "ZXY", the BVH channel
// order of many files; "ZXZ" is allowed too). Angles in radians. Throws std::invalid_argument for
// any other order string.
Eigen::Matrix3d rotation_from_euler(const std::string& order, const Eigen::Vector3d& angles);

}  // namespace arapd::geometry
