#include "geometry/body/body_model.h"

#include <cmath>
#include <string>

#include "geometry/core/error.h"

namespace arapd::geometry {
namespace {

struct Factors {
  std::vector<double> length;
  std::vector<double> girth;
  double overall = 1.0;
};

Factors shape_factors(const BodyModel& model, const Eigen::VectorXd& beta) {
  if (beta.size() != model.num_shape_parameters()) {
    throw InputError("body model: shape vector beta has " + std::to_string(beta.size()) +
                     " entries, expected " + std::to_string(model.num_shape_parameters()));
  }
  if (!beta.allFinite()) throw InputError("body model: shape vector beta has NaN/Inf entries");
  const Index J = model.skeleton.num_joints();
  Factors f{std::vector<double>(J, 1.0), std::vector<double>(J, 1.0), 1.0};
  for (Index k = 0; k < model.num_shape_parameters(); ++k) {
    const ShapeParameter& p = model.parameters[k];
    const double e = std::exp(beta(k) * p.gain);
    if (p.overall) f.overall *= e;
    for (Index j : p.length) f.length[j] *= e;
    for (Index j : p.girth) f.girth[j] *= e;
  }
  return f;
}

}  // namespace

void BodyModel::check() const {
  skeleton.check();
  weights.check(skeleton.num_joints());
  if (weights.num_vertices() != mesh.V.rows()) {
    throw InputError("body model: skinning weights cover " +
                     std::to_string(weights.num_vertices()) + " vertices, the template has " +
                     std::to_string(mesh.V.rows()));
  }
  for (const ShapeParameter& p : parameters) {
    if (!std::isfinite(p.gain)) {
      throw InputError("body model: shape parameter '" + p.name + "' has a non-finite gain");
    }
    for (const auto* list : {&p.length, &p.girth}) {
      for (Index j : *list) {
        if (j < 0 || j >= skeleton.num_joints()) {
          throw InputError("body model: shape parameter '" + p.name + "' names joint " +
                           std::to_string(j) + ", expected [0, " +
                           std::to_string(skeleton.num_joints()) + ")");
        }
      }
    }
  }
}

Skeleton shaped_skeleton(const BodyModel& model, const Eigen::VectorXd& beta) {
  const Factors f = shape_factors(model, beta);
  Skeleton s = model.skeleton;
  for (Index j = 0; j < s.num_joints(); ++j) {
    const Index p = s.joints[j].parent;
    s.joints[j].offset *= f.overall * (p >= 0 ? f.length[p] : 1.0);
  }
  return s;
}

std::vector<Eigen::Affine3d> body_transforms(const BodyModel& model, const Pose& pose,
                                             const Eigen::VectorXd& beta) {
  const Factors f = shape_factors(model, beta);
  const Skeleton& rest = model.skeleton;
  const Index J = rest.num_joints();
  const std::vector<Eigen::Isometry3d> G = forward_kinematics(shaped_skeleton(model, beta), pose);

  // Rest frames are translations to the rest joint positions (rest rotations are identity).
  std::vector<Eigen::Vector3d> X(J);
  std::vector<Index> num_children(J, 0), child(J, -1);
  for (Index j = 0; j < J; ++j) {
    const Index p = rest.joints[j].parent;
    X[j] = (p >= 0 ? X[p] : Eigen::Vector3d::Zero()) + rest.joints[j].offset;
    if (p >= 0) {
      ++num_children[p];
      child[p] = j;
    }
  }
  std::vector<Eigen::Affine3d> A(J);
  for (Index j = 0; j < J; ++j) {
    Eigen::Matrix3d M = f.girth[j] * Eigen::Matrix3d::Identity();
    if (num_children[j] == 1) {
      const Eigen::Vector3d b = rest.joints[child[j]].offset;
      if (b.norm() > 0) {
        const Eigen::Vector3d u = b.normalized();
        M += (f.length[j] - f.girth[j]) * u * u.transpose();
      }
    }
    M *= f.overall;
    // v -> G_j (M (v - X_j)): scale in joint j's rest frame, then pose.
    Eigen::Affine3d S = Eigen::Affine3d::Identity();
    S.linear() = M;
    S.translation() = -M * X[j];
    A[j] = Eigen::Affine3d(G[j].matrix()) * S;
  }
  return A;
}

MatrixX3d pose_body(const BodyModel& model, const Pose& pose, const Eigen::VectorXd& beta) {
  return linear_blend_skinning(model.mesh.V, model.weights, body_transforms(model, pose, beta));
}

}  // namespace arapd::geometry
