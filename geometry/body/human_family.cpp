// The built-in `human` family (DESIGN.md section 4): a body surface on the skeleton of a BVH
// clip, posed by the clip's frames or by bounded random angles.
//
// Conventions:
// - The clip's End Sites become leaf joints ("<parent>_end", read_bvh.h) so the surface reaches
//   the tips of the head, hands and feet. They carry no skinning weight and stay at zero rotation.
// - Units are metres: the skeleton is scaled so the rest joints span options.height along y
//   (rest_height), the surface is built, and skeleton and surface are scaled once more so the
//   template's own extent along y is exactly options.height.
// - Body parts come from joint-name keywords (CMU, Mixamo and similar naming): the bone
//   parent -> child is the segment named by the parent (CMU's LeftUpLeg -> LeftLeg is the thigh),
//   so radii and random-angle bounds are looked up by the parent's name. Zero-length bones (CMU's
//   LHipJoint, LowerBack, Neck, LeftShoulder, LeftFingerBase, LThumb hang at their parent's
//   position) get zero radii: they add no volume and no skinning influence. Thumbs get zero radii
//   too (mitten hands: a thin thumb would need a much finer grid for no use). Unknown names get
//   0.1 of the bone length, clamped to [0.015, 0.06] height units.
// - Extra volumes: a pelvis ellipsoid on the root, a chest ellipsoid on the first non-root joint
//   with three or more children (CMU's Spine1, where neck and clavicles branch), a head
//   ellipsoid on the first head joint with a child. The CMU rest pose is a T-pose with the legs
//   slightly apart, so arms and legs touch the torso only at their roots: one genus-0 surface.
// - Forward is +z (the BVH convention; CMU's toes point to +z), up is +y.
// - Poses keep the clip's joint rotations only: the root translation and any position channels
//   below the root (none in the CMU clips) are dropped, so params.npy (rotations and beta)
//   describes every shape completely.

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "geometry/body/body_family_internal.h"
#include "geometry/body/body_surface.h"
#include "geometry/body/read_bvh.h"
#include "geometry/core/error.h"

namespace arapd::geometry::detail {
namespace {

// Reference height of the radii below (metres); they scale with options.height.
constexpr double kReferenceHeight = 1.7;

enum class Part {
  kRoot,
  kPelvis,  // hip joints below the root (bone root-side -> hip)
  kThigh,
  kShin,
  kFoot,
  kToe,
  kSpine,
  kNeck,
  kHead,
  kClavicle,  // shoulder joints (bone spine-side -> upper arm)
  kUpperArm,
  kForearm,
  kHand,
  kFinger,
  kThumb,
  kOther,
};

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

bool has(const std::string& s, const char* word) {
  return s.find(word) != std::string::npos;
}

// Body part named by a joint, from keywords alone. Order matters: "forearm" before "arm",
// "upleg" before "leg", "fingerbase" (CMU's palm) before "finger".
Part part_by_name(const std::string& name) {
  const std::string n = lower(name);
  if (has(n, "thumb")) return Part::kThumb;
  if (has(n, "fingerbase") || has(n, "palm")) return Part::kHand;
  if (has(n, "finger") || has(n, "index") || has(n, "middle") || has(n, "ring") ||
      has(n, "pinky")) {
    return Part::kFinger;
  }
  if (has(n, "forearm") || has(n, "elbow") || has(n, "lowerarm")) return Part::kForearm;
  if (has(n, "hand") || has(n, "wrist")) return Part::kHand;
  if (has(n, "shoulder") || has(n, "clavicle") || has(n, "collar")) return Part::kClavicle;
  if (has(n, "arm")) return Part::kUpperArm;
  if (has(n, "upleg") || has(n, "thigh") || has(n, "upperleg")) return Part::kThigh;
  if (has(n, "hip")) return Part::kPelvis;
  if (has(n, "toe")) return Part::kToe;
  if (has(n, "foot") || has(n, "ankle")) return Part::kFoot;
  if (has(n, "leg") || has(n, "knee") || has(n, "shin") || has(n, "calf")) return Part::kShin;
  if (has(n, "head")) return Part::kHead;
  if (has(n, "neck")) return Part::kNeck;
  if (has(n, "spine") || has(n, "back") || has(n, "chest") || has(n, "torso") ||
      has(n, "abdomen") || has(n, "waist") || n == "ab") {
    return Part::kSpine;
  }
  return Part::kOther;
}

// Body part of the segment that starts at joint j. Naming conventions disagree on where a
// segment begins: CMU's LeftShoulder -> LeftArm is the clavicle and LHipJoint -> LeftUpLeg the
// pelvis, while in files with collar joints LeftShoulder -> LeftElbow is the upper arm and
// LeftHip -> LeftKnee the thigh. So a "shoulder" whose child is an elbow is an upper arm, and a
// "hip" whose child is a knee is a thigh.
Part part_of(const Skeleton& skeleton, Index j) {
  if (skeleton.joints[j].parent < 0) return Part::kRoot;
  const Part part = part_by_name(skeleton.joints[j].name);
  if (part != Part::kClavicle && part != Part::kPelvis) return part;
  for (Index c = j + 1; c < skeleton.num_joints(); ++c) {
    if (skeleton.joints[c].parent != j) continue;
    const Part child = part_by_name(skeleton.joints[c].name);
    if (part == Part::kClavicle && child == Part::kForearm) return Part::kUpperArm;
    if (part == Part::kPelvis && child == Part::kShin) return Part::kThigh;
    break;
  }
  return part;
}

struct PartStyle {
  double radius_start;  // metres at the reference height, at the segment's start
  double radius_end;    // at its end
  double bound_deg;     // random poses: Euler angles within +-bound per axis
};

PartStyle style_of(Part part) {
  switch (part) {
    case Part::kRoot:
      return {0.0, 0.0, 0.0};  // no yaw/tilt of the whole body: placement-free
    case Part::kPelvis:
      return {0.075, 0.075, 10.0};
    case Part::kThigh:
      return {0.072, 0.05, 30.0};
    case Part::kShin:
      return {0.048, 0.036, 30.0};
    case Part::kFoot:
      return {0.036, 0.03, 20.0};
    case Part::kToe:
      return {0.028, 0.02, 10.0};
    case Part::kSpine:
      return {0.105, 0.11, 12.0};
    case Part::kNeck:
      return {0.05, 0.045, 15.0};
    case Part::kHead:
      return {0.045, 0.04, 20.0};
    case Part::kClavicle:
      return {0.06, 0.05, 10.0};
    case Part::kUpperArm:
      return {0.045, 0.036, 30.0};
    case Part::kForearm:
      return {0.036, 0.027, 30.0};
    case Part::kHand:
      return {0.027, 0.024, 20.0};
    case Part::kFinger:
      return {0.022, 0.017, 10.0};
    case Part::kThumb:
      return {0.0, 0.0, 10.0};
    case Part::kOther:
      return {-1.0, -1.0, 15.0};  // radii from the bone length
  }
  return {-1.0, -1.0, 15.0};
}

std::vector<Index> count_children(const Skeleton& s) {
  std::vector<Index> n(s.num_joints(), 0);
  for (const Joint& j : s.joints) {
    if (j.parent >= 0) ++n[j.parent];
  }
  return n;
}

// The shape parameters (body_model.h) by body part: each lists the joints whose segment it
// lengthens or thickens. Gains are log-scale per unit of beta (beta is clipped at 3 sigma).
std::vector<ShapeParameter> human_parameters(const Skeleton& s) {
  const std::vector<Index> children = count_children(s);
  ShapeParameter overall{"overall_scale", {}, {}, true, 0.05};
  ShapeParameter arm{"arm_length", {}, {}, false, 0.07};
  ShapeParameter leg{"leg_length", {}, {}, false, 0.07};
  ShapeParameter torso_length{"torso_length", {}, {}, false, 0.08};
  ShapeParameter torso_girth{"torso_girth", {}, {}, false, 0.08};
  ShapeParameter limb_girth{"limb_girth", {}, {}, false, 0.08};
  ShapeParameter head{"head_size", {}, {}, false, 0.05};
  for (Index j = 0; j < s.num_joints(); ++j) {
    if (children[j] == 0) continue;  // leaves carry no weight
    // Lengths act on joints with one child only: a hub's length factor would move all its
    // children (body_model.h) without stretching any volume of its own.
    const bool chain = children[j] == 1;
    switch (part_of(s, j)) {
      case Part::kRoot:
        torso_girth.girth.push_back(j);
        break;
      case Part::kPelvis:
        torso_girth.girth.push_back(j);
        break;
      case Part::kSpine:
        if (chain) torso_length.length.push_back(j);
        torso_girth.girth.push_back(j);
        break;
      case Part::kClavicle:
        torso_girth.girth.push_back(j);
        break;
      case Part::kThigh:
      case Part::kShin:
        if (chain) leg.length.push_back(j);
        limb_girth.girth.push_back(j);
        break;
      case Part::kUpperArm:
      case Part::kForearm:
        if (chain) arm.length.push_back(j);
        limb_girth.girth.push_back(j);
        break;
      case Part::kHead:
        if (chain) head.length.push_back(j);
        head.girth.push_back(j);
        break;
      default:
        break;
    }
  }
  return {overall, arm, leg, torso_length, torso_girth, limb_girth, head};
}

// Rotation without its heading: R' = Ry(-yaw) R, where yaw is the angle of R's forward axis
// (+z) projected on the ground plane (x, z), so R' e_z has no x component and a z component >= 0.
// When the forward axis is vertical, the yaw of the lateral axis (+x) is used instead.
Eigen::Vector3d remove_heading(const Eigen::Vector3d& w) {
  const Eigen::Matrix3d R = rotation_from_axis_angle(w);
  const Eigen::Vector3d f = R * Eigen::Vector3d::UnitZ();
  double yaw = 0.0;
  if (std::hypot(f.x(), f.z()) > 1e-6) {
    yaw = std::atan2(f.x(), f.z());
  } else {
    const Eigen::Vector3d x = R * Eigen::Vector3d::UnitX();
    yaw = std::atan2(-x.z(), x.x());
  }
  return axis_angle_from_rotation(Eigen::AngleAxisd(-yaw, Eigen::Vector3d::UnitY()) * R);
}

// Frame at fractional time t in [0, F - 1]: per-joint slerp between the two nearest frames.
Pose interpolate_frames(const std::vector<Pose>& frames, double t) {
  const Index last = static_cast<Index>(frames.size()) - 1;
  const Index f0 = std::clamp(static_cast<Index>(std::floor(t)), Index{0}, last);
  const Index f1 = std::min(f0 + 1, last);
  const double a = t - f0;
  Pose p = frames[f0];
  if (a <= 0.0 || f1 == f0) return p;
  for (Index j = 0; j < p.rotations.rows(); ++j) {
    const Eigen::Quaterniond q0(rotation_from_axis_angle(frames[f0].rotations.row(j).transpose()));
    const Eigen::Quaterniond q1(rotation_from_axis_angle(frames[f1].rotations.row(j).transpose()));
    p.rotations.row(j) = axis_angle_from_rotation(q0.slerp(a, q1).toRotationMatrix()).transpose();
  }
  return p;
}

std::string frame_name(double t) {
  char buf[48];
  if (t == std::floor(t)) {
    std::snprintf(buf, sizeof buf, "frame %d", static_cast<int>(t));
  } else {
    std::snprintf(buf, sizeof buf, "frame %.2f", t);
  }
  return buf;
}

}  // namespace

FamilyRig make_human_rig(const BodyFamilyOptions& options) {
  const BvhMotion motion = end_sites_as_joints(read_bvh(options.bvh_path));
  const double extent = rest_height(motion);
  if (!(extent > 0)) {
    throw InputError("human family: '" + options.bvh_path +
                     "' has a rest skeleton of zero height along y, expected a y-up skeleton");
  }
  Skeleton skeleton = motion.skeleton;
  const double to_metres = options.height / extent;
  for (Joint& j : skeleton.joints) j.offset *= to_metres;
  const double h = options.height / kReferenceHeight;  // radii scale with the height

  const Index J = skeleton.num_joints();
  const std::vector<Index> children = count_children(skeleton);
  BodySurfaceOptions surface;
  surface.target_vertices = options.vertices;
  surface.grid_resolution = family_grid_resolution(options);
  surface.blend_radius = 0.02 * h;
  surface.bones.assign(J, BoneShape{});
  for (Index j = 1; j < J; ++j) {
    const Index p = skeleton.joints[j].parent;
    const double length = skeleton.joints[j].offset.norm();
    if (length < 1e-9 * options.height) continue;  // zero-length bone: no volume
    const PartStyle style = style_of(part_of(skeleton, p));
    if (style.radius_start < 0) {
      const double r = std::clamp(0.1 * length, 0.015 * h, 0.06 * h);
      surface.bones[j] = {r, r};
    } else {
      surface.bones[j] = {style.radius_start * h, style.radius_end * h};
    }
  }
  // Pelvis, chest and head volumes (see the conventions above).
  surface.ellipsoids.push_back(
      {0, Eigen::Vector3d(0, -0.03, 0.01) * h, Eigen::Vector3d(0.14, 0.1, 0.095) * h});
  for (Index j = 1; j < J; ++j) {
    if (children[j] >= 3) {
      surface.ellipsoids.push_back(
          {j, Eigen::Vector3d(0, 0.03, 0) * h, Eigen::Vector3d(0.14, 0.12, 0.095) * h});
      break;
    }
  }
  for (Index j = 1; j < J; ++j) {
    if (part_of(skeleton, j) != Part::kHead || children[j] == 0) continue;
    Eigen::Vector3d tip = Eigen::Vector3d::Zero();
    for (Index c = j + 1; c < J; ++c) {
      if (skeleton.joints[c].parent == j) {
        tip = skeleton.joints[c].offset;
        break;
      }
    }
    surface.ellipsoids.push_back(
        {j, 0.5 * tip + Eigen::Vector3d(0, 0, 0.015) * h, Eigen::Vector3d(0.075, 0.105, 0.09) * h});
    break;
  }

  BodySurface body = body_surface(skeleton, surface);
  // Exact standing height: scale skeleton and surface together (weights do not change).
  const double mesh_height = body.mesh.V.col(1).maxCoeff() - body.mesh.V.col(1).minCoeff();
  const double c = options.height / mesh_height;
  for (Joint& j : skeleton.joints) j.offset *= c;
  body.mesh.V *= c;

  FamilyRig rig;
  rig.model.skeleton = std::move(skeleton);
  rig.model.mesh = std::move(body.mesh);
  rig.model.weights = std::move(body.weights);
  rig.model.parameters = human_parameters(rig.model.skeleton);
  rig.frames.reserve(motion.frames.size());
  for (const Pose& f : motion.frames) {
    Pose p;
    p.rotations = f.rotations;  // root translation and joint translations dropped
    rig.frames.push_back(std::move(p));
  }
  rig.source = "built-in human: body surface on the skeleton of '" + options.bvh_path + "' (" +
               std::to_string(motion.frames.size()) + " frames), scaled to " +
               std::to_string(options.height) + " m";
  return rig;
}

// Poses. kMotion: count <= F frames are taken at evenly spaced frames f_k = floor((k + 1/2) F /
// count); count > F interpolates (per-joint slerp) at t_k = k (F - 1) / (count - 1), so every
// shape is a distinct pose and no randomness enters. Root translation is dropped and the root's
// heading removed (remove_heading). kRandom: Euler angles uniform within the part's bound per
// axis (style_of), zero at the root and at leaves.
std::vector<Pose> human_poses(const FamilyRig& rig, const BodyFamilyOptions& options,
                              FamilyRng& rng, std::vector<std::string>* names) {
  const Skeleton& s = rig.model.skeleton;
  const Index J = s.num_joints();
  const std::int64_t count = options.count;
  std::vector<Pose> poses;
  poses.reserve(static_cast<std::size_t>(count));
  names->clear();
  if (options.poses == PoseSource::kRandom) {
    const std::vector<Index> children = count_children(s);
    for (std::int64_t k = 0; k < count; ++k) {
      Pose p = Pose::rest(J);
      for (Index j = 1; j < J; ++j) {
        if (children[j] == 0) continue;
        const double b = style_of(part_of(s, j)).bound_deg * kDegree;
        p.rotations.row(j) = random_bounded_rotation(rng, Eigen::Vector3d::Constant(b)).transpose();
      }
      poses.push_back(std::move(p));
      names->push_back("random");
    }
    return poses;
  }
  const std::int64_t F = static_cast<std::int64_t>(rig.frames.size());
  for (std::int64_t k = 0; k < count; ++k) {
    double t = 0.0;
    if (count <= F) {
      t = static_cast<double>((2 * k + 1) * F / (2 * count));
    } else {
      t = static_cast<double>(k) * static_cast<double>(F - 1) / static_cast<double>(count - 1);
    }
    Pose p = interpolate_frames(rig.frames, t);
    p.root_translation.setZero();
    p.rotations.row(0) = remove_heading(p.rotations.row(0).transpose()).transpose();
    poses.push_back(std::move(p));
    names->push_back(frame_name(t));
  }
  return poses;
}

}  // namespace arapd::geometry::detail
