#pragma once
// Core value types of arapd::geometry: meshes, point sets and views of shape stacks.
//
// Conventions used everywhere in this layer:
// - Coordinates are rows: a #V by 3 matrix holds one vertex per row, in the collection's units
//   (metres for the built-in families).
// - Triangles are rows of three 0-based vertex indices, counter-clockwise seen from outside, so
//   (v1 - v0) x (v2 - v0) points outward.
// - Reference kernels compute in double; batched kernels take float32 stacks (the layout of
//   vertices.npy) and document their tolerance against the double reference.

#include <cstdint>

#include <Eigen/Core>

namespace arapd::geometry {

using Index = std::int32_t;  // vertex / face index; meshes here stay far below 2^31 elements

using MatrixX3d = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
using MatrixX3f = Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>;
using MatrixX3i = Eigen::Matrix<Index, Eigen::Dynamic, 3, Eigen::RowMajor>;
using MatrixX2i = Eigen::Matrix<Index, Eigen::Dynamic, 2, Eigen::RowMajor>;
// Row-major dense matrix, e.g. an S_a x S_b cost matrix (rows are the first collection).
using RowMatrixXd = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// A triangle mesh: V is #V by 3 positions, F is #F by 3 vertex indices.
struct TriMesh {
  MatrixX3d V;
  MatrixX3i F;
};

// A point set: P is #P by 3 positions; N is empty or #P by 3 unit normals.
struct PointSet {
  MatrixX3d P;
  MatrixX3d N;
};

// Read-only view of S shapes with n points each, float32, contiguous (S, n, 3) row-major: the
// memory layout of vertices.npy. Shape s starts at data + 3 * n * s.
struct ShapeStackView {
  const float* data = nullptr;
  std::int64_t num_shapes = 0;
  std::int64_t num_points = 0;

  const float* shape(std::int64_t s) const { return data + 3 * num_points * s; }
};

}  // namespace arapd::geometry
