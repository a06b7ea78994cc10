#pragma once
// Linear blend skinning with at most four influences per vertex.

#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "geometry/core/types.h"

namespace arapd::geometry {

// Sparse skinning weights: for vertex i, weight(i, s) of joint(i, s) for the slots s < 4.
// Unused slots have weight 0 (and any valid joint index). Weights are >= 0 and sum to 1.
struct SkinningWeights {
  Eigen::Matrix<Index, Eigen::Dynamic, 4, Eigen::RowMajor> joint;
  Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor> weight;

  Index num_vertices() const { return static_cast<Index>(joint.rows()); }
  // Throws InputError unless sizes agree, joints are in [0, num_joints), weights are finite,
  // non-negative and sum to 1 within 1e-9 per vertex.
  void check(Index num_joints) const;
};

// v'_i = sum_s weight(i, s) * A_{joint(i, s)} * v_i, with A_j the per-joint skinning transforms
// (typically G_j(pose) * S_j * G_j(rest)^-1, where S_j may scale: shape parameters). rest: #V by
// 3 template positions. Returns #V by 3 positions. Multi-threaded over vertices.
// Throws InputError when weights do not have one row per template vertex or fail
// weights.check(transforms.size()).
MatrixX3d linear_blend_skinning(const MatrixX3d& rest, const SkinningWeights& weights,
                                const std::vector<Eigen::Affine3d>& transforms);

// The same blend without the size and weight checks, for callers that checked once and blend
// many times (the body-model fit's Jacobian). Bit for bit the result of linear_blend_skinning.
MatrixX3d linear_blend_skinning_unchecked(const MatrixX3d& rest, const SkinningWeights& weights,
                                          const std::vector<Eigen::Affine3d>& transforms);

}  // namespace arapd::geometry
