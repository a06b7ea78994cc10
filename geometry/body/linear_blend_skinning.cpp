#include "geometry/body/linear_blend_skinning.h"

#include <cmath>
#include <string>

#include "geometry/core/error.h"

namespace arapd::geometry {

void SkinningWeights::check(Index num_joints) const {
  if (num_joints <= 0) {
    throw InputError("SkinningWeights: num_joints is " + std::to_string(num_joints) +
                     ", expected at least 1");
  }
  if (weight.rows() != joint.rows()) {
    throw InputError("SkinningWeights: joint has " + std::to_string(joint.rows()) +
                     " rows but weight has " + std::to_string(weight.rows()) +
                     ", expected one row per vertex in both");
  }
  for (Eigen::Index i = 0; i < joint.rows(); ++i) {
    const std::string where = "SkinningWeights: vertex " + std::to_string(i);
    double sum = 0.0;
    for (int s = 0; s < 4; ++s) {
      const Index j = joint(i, s);
      const double w = weight(i, s);
      if (j < 0 || j >= num_joints) {
        throw InputError(where + " slot " + std::to_string(s) + " names joint " +
                         std::to_string(j) + ", expected a joint in [0, " +
                         std::to_string(num_joints) + ")");
      }
      if (!std::isfinite(w) || w < 0.0) {
        throw InputError(where + " slot " + std::to_string(s) + " has weight " + std::to_string(w) +
                         ", expected a finite value >= 0");
      }
      sum += w;
    }
    if (std::abs(sum - 1.0) > 1e-9) {
      throw InputError(where + " has weights summing to " + std::to_string(sum) +
                       ", expected 1 (within 1e-9)");
    }
  }
}

MatrixX3d linear_blend_skinning(const MatrixX3d& rest, const SkinningWeights& weights,
                                const std::vector<Eigen::Affine3d>& transforms) {
  if (weights.num_vertices() != rest.rows()) {
    throw InputError("linear_blend_skinning: weights cover " +
                     std::to_string(weights.num_vertices()) + " vertices, expected one row per " +
                     "template vertex (" + std::to_string(rest.rows()) + ")");
  }
  weights.check(static_cast<Index>(transforms.size()));
  return linear_blend_skinning_unchecked(rest, weights, transforms);
}

MatrixX3d linear_blend_skinning_unchecked(const MatrixX3d& rest, const SkinningWeights& weights,
                                          const std::vector<Eigen::Affine3d>& transforms) {
  const Eigen::Index n = rest.rows();
  MatrixX3d out(n, 3);
  // Blend the 3x4 matrices first, then apply once: v' = (sum_s w_s A_s) v.
#pragma omp parallel for schedule(static)
  for (Eigen::Index i = 0; i < n; ++i) {
    Eigen::Matrix<double, 3, 4> M = Eigen::Matrix<double, 3, 4>::Zero();
    for (int s = 0; s < 4; ++s) {
      const double w = weights.weight(i, s);
      if (w != 0.0) M += w * transforms[static_cast<std::size_t>(weights.joint(i, s))].affine();
    }
    out.row(i) = (M.leftCols<3>() * rest.row(i).transpose() + M.col(3)).transpose();
  }
  return out;
}

}  // namespace arapd::geometry
