#pragma once
// Conversions between the Eigen types of geometry/ and LibTorch tensors, and the (de)serialization
// of non-module data (sparse matrices, meshes) into checkpoint archives as dense tensors: sparse
// tensors are kept out of archives so a checkpoint loads with any LibTorch build and device.

#include <memory>
#include <string>

#include <torch/torch.h>

#include "geometry/core/shape_stack.h"
#include "geometry/core/types.h"
#include "learn/mesh/mesh_hierarchy.h"

namespace arapd::learn {

// A fixed sparse matrix (a Laplacian, a pooling map) applied to dense features inside autograd.
// On the CPU the product and its backward (the transpose product) run through Eigen's row-major
// sparse x dense kernel, several times faster than LibTorch 1.13's COO product whose backward
// transposes and re-sorts the matrix on every call; on another device it is a COO product
// (cuSPARSE on CUDA) with LibTorch's own autograd.
class SparseOperator {
 public:
  SparseOperator() = default;
  SparseOperator(const SparseMatrixd& m, const torch::Device& device);

  // x: (cols, F) -> (rows, F) = M x, differentiable with respect to x.
  torch::Tensor apply(const torch::Tensor& x) const;

  std::int64_t rows() const { return rows_; }
  std::int64_t cols() const { return cols_; }

  using Matrix = Eigen::SparseMatrix<float, Eigen::RowMajor>;
  const Matrix& matrix() const { return *matrix_; }
  const Matrix& transpose() const { return *transpose_; }

 private:
  std::int64_t rows_ = 0, cols_ = 0;
  std::shared_ptr<const Matrix> matrix_, transpose_;  // shared: copies of an operator are cheap
  torch::Tensor coo_;                                 // off-CPU devices only
};

// Shapes `indices` of `stack` as a (B, n, 3) float32 tensor on `device`.
torch::Tensor to_tensor(const geometry::ShapeStack& stack, const std::vector<std::int64_t>& indices,
                        const torch::Device& device);
// One n by 3 shape as a (1, n, 3) float32 tensor.
torch::Tensor to_tensor(const geometry::MatrixX3d& V, const torch::Device& device);
// A matrix (rows by cols, e.g. latent codes) as a (rows, cols) float32 tensor on `device`; the
// inverse of to_eigen for float data.
torch::Tensor matrix_to_tensor(const Eigen::MatrixXd& m, const torch::Device& device);
// The same with the dtype and device of `like` (a double decoder gets double points).
torch::Tensor matrix_to_tensor_like(const Eigen::MatrixXd& m, const torch::Tensor& like);
// A 2-D tensor (any dtype and device) as a double matrix of the same shape.
Eigen::MatrixXd to_eigen(const torch::Tensor& matrix);
// Row b of a (B, n, 3) tensor as an n by 3 double matrix.
geometry::MatrixX3d to_matrix(const torch::Tensor& shapes, std::int64_t b);

// Archive helpers: `key` names a sub-archive holding the parts as dense tensors.
void write_sparse(torch::serialize::OutputArchive& archive, const std::string& key,
                  const SparseMatrixd& m);
SparseMatrixd read_sparse(torch::serialize::InputArchive& archive, const std::string& key);
void write_mesh_part(torch::serialize::OutputArchive& archive, const std::string& key,
                     const geometry::TriMesh& mesh);
geometry::TriMesh read_mesh_part(torch::serialize::InputArchive& archive, const std::string& key);
void write_hierarchy(torch::serialize::OutputArchive& archive, const MeshHierarchy& hierarchy);
MeshHierarchy read_hierarchy(torch::serialize::InputArchive& archive);

// A scalar stored as a 0-d double tensor / read back.
void write_scalar(torch::serialize::OutputArchive& archive, const std::string& key, double value);
double read_scalar(torch::serialize::InputArchive& archive, const std::string& key);

// Writes an archive to `path` through geometry::write_file_atomically (serialized in memory
// first: torch's own file writer throws from its destructor when a write fails mid-archive, a
// full disk, which ends the process with std::terminate instead of an error the caller can
// report). Throws geometry::OutputError naming the file.
void save_archive_atomically(const std::string& path, torch::serialize::OutputArchive& archive);

}  // namespace arapd::learn
