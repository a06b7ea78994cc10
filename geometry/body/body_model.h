#pragma once
// A rigged parametric body model: skeleton + template surface + skinning weights + shape
// parameters, evaluated by linear blend skinning. It plays the role SMPL and SMAL play in the
// paper (section "Experimental Setup"): the built-in families are drawn from it, and metric e_t
// fits it back to generated shapes.
//
// Shape parameters act through per-joint scalings applied in the rest pose, before posing:
//   A_j = G_j(pose, scaled skeleton) * S_j * G_j(rest)^-1,   v' = sum_j w_ij A_j v_i,
// where G_j are forward-kinematics transforms (geometry/body/skeleton.h) and S_j scales about joint
// j's rest position. A joint with exactly one child has a bone direction b_j (towards the child);
// S_j scales by length_j along b_j and by girth_j across it. A joint with several children or
// none scales isotropically by girth_j (torso hubs, heads, hands, paws). The scaled skeleton
// multiplies each offset (the bone from parent p to joint j) by length_p and everything by the
// overall scale, so the children of a lengthened bone move with its end. Both factors are
// products of exp(beta_k * gain) over the parameters k that list the joint: beta = 0 is the
// template, and a parameter's effect is multiplicative and symmetric in beta.

#include <string>
#include <vector>

#include "geometry/body/linear_blend_skinning.h"
#include "geometry/body/skeleton.h"
#include "geometry/core/types.h"

namespace arapd::geometry {

// What one shape parameter changes.
struct ShapeParameter {
  std::string name;           // e.g. "leg_length"
  std::vector<Index> length;  // joints whose bone length scales by exp(beta * gain)
  std::vector<Index> girth;   // joints whose girth scales by exp(beta * gain)
  bool overall = false;       // scales the whole body (every offset and every S_j)
  double gain = 0.1;          // log-scale per unit of beta
};

struct BodyModel {
  Skeleton skeleton;                       // rest skeleton (template shape, beta = 0)
  TriMesh mesh;                            // template surface in the rest pose
  SkinningWeights weights;                 // mesh.V.rows() vertices, joints of skeleton
  std::vector<ShapeParameter> parameters;  // shape space, beta has parameters.size() entries

  Index num_shape_parameters() const { return static_cast<Index>(parameters.size()); }
  // Throws InputError when sizes disagree or a parameter names a joint out of range.
  void check() const;
};

// Per-joint skinning transforms A_j for a pose and shape vector beta (see above).
// Throws InputError when pose or beta have the wrong size.
std::vector<Eigen::Affine3d> body_transforms(const BodyModel& model, const Pose& pose,
                                             const Eigen::VectorXd& beta);

// The posed and shaped surface positions, #V by 3 (connectivity model.mesh.F).
MatrixX3d pose_body(const BodyModel& model, const Pose& pose, const Eigen::VectorXd& beta);

// The skeleton scaled by beta (offsets multiplied by the parent's length factor and the overall
// scale), whose forward kinematics place the joints of pose_body's surface.
Skeleton shaped_skeleton(const BodyModel& model, const Eigen::VectorXd& beta);

}  // namespace arapd::geometry
