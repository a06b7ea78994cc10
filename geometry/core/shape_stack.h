#pragma once
// An owning stack of S shapes with n points each, float32, in the (S, n, 3) row-major layout of
// vertices.npy / points.npy (DESIGN.md section 4). ShapeStackView (types.h) is its read-only
// view for the batched kernels.

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "geometry/core/types.h"

namespace arapd::geometry {

// Row-major float32 matrix, e.g. the S x P parameters of params.npy.
using RowMatrixXf = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct ShapeStack {
  std::int64_t num_shapes = 0;  // S
  std::int64_t num_points = 0;  // n, points (or vertices) per shape
  std::vector<float> data;      // 3 * n * S values; point i of shape s at data[3 * (n * s + i)]

  ShapeStack() = default;
  // S shapes of n points, all zero.
  ShapeStack(std::int64_t shapes, std::int64_t points)
      : num_shapes(shapes),
        num_points(points),
        data(static_cast<std::size_t>(3 * shapes * points), 0.0f) {}

  bool empty() const { return num_shapes == 0; }

  // Shape s as an n by 3 matrix aliasing data.
  Eigen::Map<MatrixX3f> shape(std::int64_t s) {
    return Eigen::Map<MatrixX3f>(data.data() + 3 * num_points * s, num_points, 3);
  }
  Eigen::Map<const MatrixX3f> shape(std::int64_t s) const {
    return Eigen::Map<const MatrixX3f>(data.data() + 3 * num_points * s, num_points, 3);
  }

  ShapeStackView view() const { return {data.data(), num_shapes, num_points}; }
};

}  // namespace arapd::geometry
