#pragma once
// The built-in shape families (DESIGN.md section 4): `human` (a body surface on the skeleton of a
// CMU motion-capture clip, posed by its frames) and `animal` (a procedural quadruped posed by gait
// cycles). Both are draws from a BodyModel (geometry/body/body_model.h) with per-shape pose and
// shape parameters, stored with every shape so the model can be evaluated again at any parameters
// (metric e_t).
//
// Conventions (details in human_family.cpp and animal_family.cpp):
// - Metres, y up, forward +z. The human template is scaled to exactly `height` along y; the
//   animal is about 1 m from snout to rump.
// - Human joints: the clip's joints in file order, then its End Sites as leaf joints
//   "<parent>_end" (zero rotation, no skinning weight). Bone radii come from joint-name
//   keywords (thigh, shin, spine, ...); zero-length bones get none.
// - kMotion (human): count <= F frames are taken at f_k = floor((k + 1/2) F / count); count > F
//   interpolates (per-joint slerp) at t_k = k (F - 1) / (count - 1). Root translation is dropped
//   and the root's heading removed: the root rotation is turned about y until its forward axis
//   (+z) projects onto +z on the ground plane. shape_names say which frame ("frame 172",
//   "frame 0.50").
// - kMotion (animal): a gait (walk, trot, gallop) and a phase drawn per shape, plus Euler
//   offsets within +-6 degrees per joint. kRandom: Euler angles within per-part bounds (at most
//   +-30 degrees per axis), zero at the root (so no placement) and at leaves.
// - Shape parameters beta ~ N(0, shape_sigma^2), clipped at +-3 shape_sigma, from a random
//   stream separate from the poses': the pose source does not change them.
// - params.npy columns: "<joint>.rx", "<joint>.ry", "<joint>.rz" (the joint's axis-angle
//   vector, radians, joint-major) for every joint, then "beta.<name>" per shape parameter
//   (human: overall_scale, arm_length, leg_length, torso_length, torso_girth, limb_girth,
//   head_size; animal: overall_scale, leg_length, body_length, neck_length, tail_length,
//   body_girth, leg_girth, head_size). Shapes are computed from the float32-rounded
//   parameters, so pose_body(model, params[k]) reproduces vertices[k] to float32 rounding.
// - The template is float32-exact (what template.ply stores), so read_body_model gives back
//   the model bit for bit. Deterministic for a seed, for any thread count.

#include <cstdint>
#include <string>

#include "geometry/body/body_model.h"
#include "geometry/collection/shape_collection.h"

namespace arapd::geometry {

enum class FamilyKind { kHuman, kAnimal };

enum class PoseSource {
  kMotion,  // human: frames of the BVH clip; animal: walk, trot and gallop cycles
  kRandom,  // bounded random joint angles
};

struct BodyFamilyOptions {
  FamilyKind family = FamilyKind::kHuman;
  std::int64_t count = 200;  // shapes to draw
  Index vertices = 1500;     // template vertices (6890 for SMPL-scale runs)
  std::uint64_t seed = 0;    // every random choice derives from it
  PoseSource poses = PoseSource::kMotion;
  // human only: the clip whose skeleton and frames are used.
  std::string bvh_path = "/usr/share/assimp/models/BVH/01_01.bvh";
  double height = 1.7;         // metres: the template is scaled to this standing height
  double shape_sigma = 1.0;    // shape parameters beta ~ N(0, shape_sigma^2), clipped at 3 sigma
  double test_fraction = 0.1;  // stored, seeded split
  // Marching-cubes samples along the template's longest axis (BodySurfaceOptions::
  // grid_resolution); 0 chooses one from `vertices` (finer for more vertices).
  Index grid_resolution = 0;
};

// The family's parametric model (skeleton, template, weights, shape parameters), built
// deterministically from the options (family, vertices, bvh_path, height).
BodyModel make_body_model(const BodyFamilyOptions& options);

// Draws `count` shapes: poses (from the clip's frames, subsampled evenly over the clip, root
// translation and heading removed so shapes differ by deformation, not placement; or gait
// cycles; or random), shape parameters per shape. params.npy columns: the pose's axis-angle
// rotations (J x 3, joint-major) then beta; parameter names say which. The model's files are
// written with the collection (see write_body_family), so read_body_model can rebuild it.
ShapeCollection make_body_family(const BodyFamilyOptions& options, BodyModel* model = nullptr);

// The options that drew a built-in collection, read back from its manifest (family, and the
// attributes "poses", "seed", "shape_sigma", and for human "bvh" and "height"); `vertices` is
// the template's vertex count. What a caller redraws from the same generator, e.g. a fresh
// reference set for d_W (issue 16: against the distribution, not the training shapes) with
// another seed and count. Throws InputError naming the field when the manifest is not a
// built-in family's or an attribute is missing or malformed. The manifest stores height and
// shape_sigma to 6 decimals: a caller should check that the redrawn template matches.
BodyFamilyOptions family_options(const CollectionManifest& manifest, Index vertices);

// Writes the collection and its model into dir (atomically, like write_shape_collection): the
// model lives in body_model.json (skeleton, shape parameters) and skin_joints.npy /
// skin_weights.npy (#V x 4); the template is template.ply.
void write_body_family(const std::string& dir, const ShapeCollection& collection,
                       const BodyModel& model, bool overwrite = false);

// Rebuilds the model of a dataset folder written by write_body_family. Throws InputError naming
// the file when the folder has no model or its files disagree with the template.
BodyModel read_body_model(const std::string& dir);

}  // namespace arapd::geometry
