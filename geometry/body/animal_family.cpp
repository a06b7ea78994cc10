// The built-in `animal` family (DESIGN.md section 4): a procedural quadruped (about 1 m from
// snout to rump, 0.6 m at the withers; metres, y up, facing +z, lateral axis x) posed by walk,
// trot and gallop cycles or by bounded random angles.
//
// Skeleton (parents first): pelvis (root) -> spine1..spine3 -> chest -> neck1 -> neck2 -> head
// -> snout; pelvis -> tail1..tail4 -> tail_tip; pelvis -> {l,r}_hip -> knee -> hock -> hind_paw
// -> hind_toe; chest -> {l,r}_shoulder -> elbow -> wrist -> fore_paw -> fore_toe. Legs hang
// 0.2 m apart and tail and neck leave the torso away from them, so every limb touches the torso
// only at its root and the surface is one genus-0 component.
//
// Gaits (a stride phase phi in [0, 1), per-leg offsets o_l, psi = 2 pi (phi + o_l)): the upper
// leg joint swings about the lateral axis by A_swing sin(psi), the lower joints flex by
// A_flex (1 + cos(psi)) / 2 (the lifted leg folds), the spine sways (yaw, walk and trot) or
// flexes (pitch, gallop), the neck bobs and the tail waves. Offsets: walk (lateral sequence)
// LH 0, LF 0.25, RH 0.5, RF 0.75; trot (diagonal pairs) LH = RF = 0, RH = LF = 0.5; gallop
// (rotary) LF 0, RF 0.1, RH 0.5, LH 0.6. Every joint then gets a bounded random offset (Euler
// angles within +-6 degrees per axis).

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "geometry/body/body_family_internal.h"
#include "geometry/body/body_surface.h"
#include "geometry/core/error.h"

namespace arapd::geometry::detail {
namespace {

struct Builder {
  Skeleton skeleton;
  BodySurfaceOptions surface;

  // Adds joint `name` at `offset` (metres) from `parent`; the bone parent -> name gets radii
  // r_start (at the parent) and r_end.
  void add(const std::string& name, const std::string& parent, double x, double y, double z,
           double r_start, double r_end) {
    Joint j;
    j.name = name;
    j.parent = parent.empty() ? -1 : skeleton.find(parent);
    j.offset = Eigen::Vector3d(x, y, z);
    skeleton.joints.push_back(j);
    surface.bones.push_back({r_start, r_end});
  }
};

constexpr std::array<const char*, 2> kSides = {"l_", "r_"};

Builder animal_builder() {
  Builder b;
  b.add("pelvis", "", 0, 0.57, -0.3, 0, 0);
  b.add("spine1", "pelvis", 0, 0.01, 0.15, 0.13, 0.135);
  b.add("spine2", "spine1", 0, 0.015, 0.15, 0.135, 0.14);
  b.add("spine3", "spine2", 0, 0.01, 0.15, 0.14, 0.14);
  b.add("chest", "spine3", 0, -0.01, 0.12, 0.14, 0.135);
  b.add("neck1", "chest", 0, 0.08, 0.08, 0.09, 0.07);
  b.add("neck2", "neck1", 0, 0.09, 0.06, 0.07, 0.06);
  b.add("head", "neck2", 0, 0.06, 0.04, 0.06, 0.055);
  b.add("snout", "head", 0, -0.04, 0.17, 0.045, 0.03);
  b.add("tail1", "pelvis", 0, 0.02, -0.1, 0.05, 0.035);
  b.add("tail2", "tail1", 0, -0.02, -0.12, 0.035, 0.03);
  b.add("tail3", "tail2", 0, -0.03, -0.12, 0.03, 0.025);
  b.add("tail4", "tail3", 0, -0.04, -0.11, 0.025, 0.021);
  b.add("tail_tip", "tail4", 0, -0.04, -0.1, 0.021, 0.018);
  for (int side = 0; side < 2; ++side) {
    const std::string p = kSides[side];
    const double x = side == 0 ? 1.0 : -1.0;
    b.add(p + "hip", "pelvis", 0.1 * x, -0.06, 0, 0.08, 0.07);
    b.add(p + "knee", p + "hip", 0.01 * x, -0.2, 0.06, 0.07, 0.045);
    b.add(p + "hock", p + "knee", 0, -0.18, -0.08, 0.042, 0.03);
    b.add(p + "hind_paw", p + "hock", 0, -0.12, 0.01, 0.028, 0.025);
    b.add(p + "hind_toe", p + "hind_paw", 0, -0.015, 0.06, 0.027, 0.022);
  }
  for (int side = 0; side < 2; ++side) {
    const std::string p = kSides[side];
    const double x = side == 0 ? 1.0 : -1.0;
    b.add(p + "shoulder", "chest", 0.09 * x, -0.07, 0, 0.075, 0.06);
    b.add(p + "elbow", p + "shoulder", 0.01 * x, -0.2, -0.04, 0.055, 0.04);
    b.add(p + "wrist", p + "elbow", 0, -0.2, 0.02, 0.035, 0.027);
    b.add(p + "fore_paw", p + "wrist", 0, -0.1, 0.01, 0.026, 0.024);
    b.add(p + "fore_toe", p + "fore_paw", 0, -0.015, 0.06, 0.025, 0.02);
  }
  BodyEllipsoid head;
  head.joint = b.skeleton.find("head");
  head.center = Eigen::Vector3d(0, 0.0, 0.05);
  head.semi_axes = Eigen::Vector3d(0.065, 0.07, 0.1);
  b.surface.ellipsoids.push_back(head);
  b.surface.blend_radius = 0.02;
  return b;
}

std::vector<Index> joints(const Skeleton& s, const std::vector<std::string>& names,
                          bool both_sides) {
  std::vector<Index> out;
  for (const std::string& n : names) {
    if (both_sides) {
      for (const char* side : kSides) out.push_back(s.find(side + n));
    } else {
      out.push_back(s.find(n));
    }
  }
  return out;
}

std::vector<ShapeParameter> animal_parameters(const Skeleton& s) {
  const std::vector<Index> spine = joints(s, {"spine1", "spine2", "spine3"}, false);
  const std::vector<Index> legs =
      joints(s, {"hip", "knee", "hock", "shoulder", "elbow", "wrist"}, true);
  std::vector<Index> leg_girth = legs;
  for (Index j : joints(s, {"hind_paw", "fore_paw"}, true)) leg_girth.push_back(j);
  std::vector<Index> body_girth = spine;
  body_girth.push_back(s.find("pelvis"));
  body_girth.push_back(s.find("chest"));
  const Index head = s.find("head");
  return {
      {"overall_scale", {}, {}, true, 0.08},
      {"leg_length", legs, {}, false, 0.08},
      {"body_length", spine, {}, false, 0.08},
      {"neck_length", joints(s, {"neck1", "neck2"}, false), {}, false, 0.1},
      {"tail_length", joints(s, {"tail1", "tail2", "tail3", "tail4"}, false), {}, false, 0.1},
      {"body_girth", {}, body_girth, false, 0.08},
      {"leg_girth", {}, leg_girth, false, 0.08},
      {"head_size", {head}, {head}, false, 0.06},
  };
}

enum class Gait { kWalk, kTrot, kGallop };

struct GaitStyle {
  const char* name;
  // Phase offsets of the legs: left hind, right hind, left fore, right fore.
  std::array<double, 4> offsets;
  double swing_deg;        // upper leg joint amplitude
  double flex_deg;         // lower leg joints, full fold
  double spine_yaw_deg;    // lateral sway of the spine
  double spine_pitch_deg;  // flexion/extension of the spine (gallop)
  double neck_deg;         // neck bob (pitch, twice per stride except in the gallop)
  double tail_deg;         // tail wave
};

GaitStyle gait_style(Gait g) {
  switch (g) {
    case Gait::kWalk:
      return {"walk", {0.0, 0.5, 0.25, 0.75}, 18, 25, 4, 0, 5, 10};
    case Gait::kTrot:
      return {"trot", {0.0, 0.5, 0.5, 0.0}, 25, 35, 2, 2, 4, 12};
    case Gait::kGallop:
      return {"gallop", {0.6, 0.5, 0.0, 0.1}, 35, 45, 0, 10, 10, 15};
  }
  return {"walk", {0.0, 0.5, 0.25, 0.75}, 18, 25, 4, 0, 5, 10};
}

void add_rotation(Pose* p, Index j, const Eigen::Vector3d& w) {
  const Eigen::Matrix3d R =
      rotation_from_axis_angle(w) * rotation_from_axis_angle(p->rotations.row(j).transpose());
  p->rotations.row(j) = axis_angle_from_rotation(R).transpose();
}

Eigen::Vector3d about_x(double radians) {
  return Eigen::Vector3d(radians, 0, 0);
}
Eigen::Vector3d about_y(double radians) {
  return Eigen::Vector3d(0, radians, 0);
}

Pose gait_pose(const Skeleton& s, Gait gait, double phi) {
  const GaitStyle g = gait_style(gait);
  Pose p = Pose::rest(s.num_joints());
  const double w = 2.0 * kFamilyPi * phi;
  // Legs: upper joint swings, the two joints below fold (signs give a knee forward and a hock
  // back on the hind legs, an elbow back and a wrist forward on the fore legs).
  struct Leg {
    const char* upper;
    const char* middle;
    const char* lower;
    double middle_sign, lower_sign;
  };
  const std::array<Leg, 2> kinds = {Leg{"hip", "knee", "hock", 1.0, -1.0},
                                    Leg{"shoulder", "elbow", "wrist", -1.0, 1.0}};
  for (int fore = 0; fore < 2; ++fore) {
    for (int side = 0; side < 2; ++side) {
      const Leg& leg = kinds[fore];
      const std::string pre = kSides[side];
      const double psi = w + 2.0 * kFamilyPi * g.offsets[2 * fore + side];
      const double fold = 0.5 * (1.0 + std::cos(psi));
      p.rotations.row(s.find(pre + leg.upper)) =
          about_x(g.swing_deg * kDegree * std::sin(psi)).transpose();
      p.rotations.row(s.find(pre + leg.middle)) =
          about_x(leg.middle_sign * g.flex_deg * kDegree * fold).transpose();
      p.rotations.row(s.find(pre + leg.lower)) =
          about_x(leg.lower_sign * 0.8 * g.flex_deg * kDegree * fold).transpose();
    }
  }
  for (const char* n : {"spine1", "spine2", "spine3"}) {
    p.rotations.row(s.find(n)) = Eigen::Vector3d(g.spine_pitch_deg * kDegree * std::sin(w),
                                                 g.spine_yaw_deg * kDegree * std::sin(w), 0)
                                     .transpose();
  }
  const double bob = gait == Gait::kGallop ? std::sin(w) : std::sin(2 * w);
  for (const char* n : {"neck1", "neck2"}) {
    p.rotations.row(s.find(n)) = about_x(g.neck_deg * kDegree * bob).transpose();
  }
  const std::array<const char*, 4> tail = {"tail1", "tail2", "tail3", "tail4"};
  for (int k = 0; k < 4; ++k) {
    p.rotations.row(s.find(tail[k])) =
        about_y(g.tail_deg * kDegree * std::sin(w - 0.6 * k)).transpose();
  }
  return p;
}

// Random-pose bounds (degrees per Euler axis) by joint; leaves and the root stay at zero.
double random_bound_deg(const std::string& name) {
  if (name == "pelvis") return 0.0;
  if (name.rfind("spine", 0) == 0 || name == "chest") return 10.0;
  if (name.rfind("neck", 0) == 0 || name == "head") return 20.0;
  if (name.rfind("tail", 0) == 0) return 30.0;
  return 30.0;  // legs
}

}  // namespace

FamilyRig make_animal_rig(const BodyFamilyOptions& options) {
  Builder b = animal_builder();
  b.surface.target_vertices = options.vertices;
  b.surface.grid_resolution = family_grid_resolution(options);
  BodySurface body = body_surface(b.skeleton, b.surface);
  FamilyRig rig;
  rig.model.skeleton = std::move(b.skeleton);
  rig.model.mesh = std::move(body.mesh);
  rig.model.weights = std::move(body.weights);
  rig.model.parameters = animal_parameters(rig.model.skeleton);
  rig.source = "built-in animal: procedural quadruped, walk/trot/gallop cycles";
  return rig;
}

std::vector<Pose> animal_poses(const FamilyRig& rig, const BodyFamilyOptions& options,
                               FamilyRng& rng, std::vector<std::string>* names) {
  const Skeleton& s = rig.model.skeleton;
  const Index J = s.num_joints();
  std::vector<Index> children(J, 0);
  for (const Joint& j : s.joints) {
    if (j.parent >= 0) ++children[j.parent];
  }
  std::vector<Pose> poses;
  poses.reserve(static_cast<std::size_t>(options.count));
  names->clear();
  for (std::int64_t k = 0; k < options.count; ++k) {
    if (options.poses == PoseSource::kRandom) {
      Pose p = Pose::rest(J);
      for (Index j = 1; j < J; ++j) {
        if (children[j] == 0) continue;
        const double b = random_bound_deg(s.joints[j].name) * kDegree;
        // Legs swing mostly about the lateral axis: a third of the bound across it.
        const bool leg =
            s.joints[j].name.rfind("l_", 0) == 0 || s.joints[j].name.rfind("r_", 0) == 0;
        const Eigen::Vector3d bound =
            leg ? Eigen::Vector3d(b, b / 3, b / 3) : Eigen::Vector3d::Constant(b);
        p.rotations.row(j) = random_bounded_rotation(rng, bound).transpose();
      }
      poses.push_back(std::move(p));
      names->push_back("random");
      continue;
    }
    const Gait gait = static_cast<Gait>(std::min<int>(2, static_cast<int>(rng.uniform() * 3)));
    const double phi = rng.uniform();
    Pose p = gait_pose(s, gait, phi);
    for (Index j = 1; j < J; ++j) {
      if (children[j] == 0) continue;
      add_rotation(&p, j, random_bounded_rotation(rng, Eigen::Vector3d::Constant(6.0 * kDegree)));
    }
    char buf[64];
    std::snprintf(buf, sizeof buf, "%s phase %.3f", gait_style(gait).name, phi);
    poses.push_back(std::move(p));
    names->push_back(buf);
  }
  return poses;
}

}  // namespace arapd::geometry::detail
