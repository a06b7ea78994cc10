#pragma once
// Reading BVH motion capture (the Biovision hierarchy format; the CMU clips that pose the
// built-in human family, DESIGN.md section 4) into a Skeleton and one Pose per frame.
//
// Conventions:
// - Joints: every ROOT and JOINT entry, in file order (parents first), with OFFSET as the rest
//   offset. One ROOT per file. End Sites are not joints (the CMU clips keep their 31 joints);
//   they come back in end_sites, with the offset from their parent joint, so a body surface can
//   reach the tips of the head, hands and feet.
// - Rotation channels compose in the order listed, as intrinsic rotations about the joint's
//   axes: for "CHANNELS 3 Zrotation Xrotation Yrotation" the local rotation is
//   R = Rz(z) * Rx(x) * Ry(y), angles in degrees in the file; Pose holds it as axis-angle in
//   radians. Any subset and order of the six channel names is accepted.
// - Position channels REPLACE the corresponding offset component (as assimp and Blender read
//   the root): in each frame the joint sits at (Xposition, Yposition, Zposition) in its parent's
//   frame, components without a channel keep the OFFSET value. Pose stores this as a
//   displacement from the offset: root_translation = position - OFFSET for the root, and
//   joint_translations (left empty unless a non-root joint has position channels) for the
//   others. So forward_kinematics(skeleton, frames[f]) gives the joint positions a BVH viewer
//   shows; the root's world position is the file's root position, OFFSET not added twice.
// - Units are those of the file (BVH has no unit field; the CMU conversions use the ASF length
//   unit, about 5.6 cm; Boxing_Toes looks like centimetres). rest_height() helps to normalize.

#include <string>
#include <vector>

#include <Eigen/Core>

#include "geometry/body/skeleton.h"
#include "geometry/core/types.h"

namespace arapd::geometry {

// An End Site: a bone tip without a joint of its own.
struct BvhEndSite {
  Index parent = -1;                                 // joint the site hangs from
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();  // OFFSET, in the parent's frame
};

struct BvhMotion {
  Skeleton skeleton;                  // ROOT and JOINT entries, file order, offsets from OFFSET
  std::vector<BvhEndSite> end_sites;  // in file order
  std::vector<Pose> frames;           // one per MOTION frame line, at least one
  double frame_time = 0.0;            // seconds per frame ("Frame Time:"), > 0
  std::string units = "as in file";   // BVH does not say; see rest_height()
};

// Reads a BVH file. Tolerates any whitespace layout, tabs and CRLF line ends; each frame must be
// one line. Throws InputError naming the file and line for: a missing, empty or truncated file,
// a missing HIERARCHY or MOTION section, unbalanced braces, a second ROOT, duplicate joint
// names, unknown or repeated channel names, a CHANNELS count that does not match its list,
// "Frames: 0" (a BVH without frames), a frame line with the wrong number of values, fewer frame
// lines than "Frames:" says, and non-numeric or non-finite (NaN, inf) numbers. Lines after the
// declared number of frames are ignored (some exporters write one frame more than they count).
BvhMotion read_bvh(const std::string& path);

// World positions (#end_sites by 3) of the end sites for the joint transforms G of
// forward_kinematics.
MatrixX3d end_site_positions(const std::vector<BvhEndSite>& end_sites,
                             const std::vector<Eigen::Isometry3d>& G);

// The same motion with every End Site turned into a leaf joint named "<parent>_end" (with "_2",
// "_3", ... appended should that name be taken), appended after the file's joints so their
// indices do not change; frames get zero rotations for the new joints and end_sites comes back
// empty. For callers that want bone tips as joints (e.g. a body surface around the skeleton).
BvhMotion end_sites_as_joints(const BvhMotion& motion);

// Extent of the rest pose (joints and end sites) along the up axis (0 = x, 1 = y, 2 = z; BVH
// files are usually y-up), in the file's units: divide by it to normalize a skeleton's height.
double rest_height(const BvhMotion& motion, int up_axis = 1);

}  // namespace arapd::geometry
