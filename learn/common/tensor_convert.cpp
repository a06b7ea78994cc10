#include "learn/common/tensor_convert.h"

#include <vector>

#include "geometry/core/file_util.h"

namespace arapd::learn {

namespace {

using RowMatrixXf = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

torch::Tensor multiply(const SparseOperator::Matrix& m, const torch::Tensor& x) {
  const torch::Tensor input = x.contiguous();
  torch::Tensor y = torch::empty({m.rows(), input.size(1)}, input.options());
  Eigen::Map<const RowMatrixXf> X(input.data_ptr<float>(), input.size(0), input.size(1));
  Eigen::Map<RowMatrixXf> Y(y.data_ptr<float>(), y.size(0), y.size(1));
  Y.noalias() = m * X;
  return y;
}

// y = M x with dy/dx^T g = M^T g. The operator's address travels through the autograd context;
// the operator is owned by the module and outlives the graph.
struct SparseProduct : public torch::autograd::Function<SparseProduct> {
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& x,
                               std::int64_t op) {
    ctx->saved_data["op"] = op;
    return multiply(reinterpret_cast<const SparseOperator*>(op)->matrix(), x);
  }
  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx,
                                                 torch::autograd::variable_list grad) {
    const auto* op = reinterpret_cast<const SparseOperator*>(ctx->saved_data["op"].toInt());
    return {multiply(op->transpose(), grad[0]), torch::Tensor()};
  }
};

}  // namespace

SparseOperator::SparseOperator(const SparseMatrixd& m, const torch::Device& device)
    : rows_(m.rows()), cols_(m.cols()) {
  auto matrix = std::make_shared<Matrix>(m.cast<float>());
  matrix->makeCompressed();
  auto transpose = std::make_shared<Matrix>(matrix->transpose());
  transpose->makeCompressed();
  matrix_ = matrix;
  transpose_ = transpose;
  if (!device.is_cpu()) {
    std::vector<std::int64_t> r, c;
    std::vector<float> v;
    for (int i = 0; i < matrix->outerSize(); ++i)
      for (Matrix::InnerIterator it(*matrix, i); it; ++it) {
        r.push_back(it.row());
        c.push_back(it.col());
        v.push_back(it.value());
      }
    const auto nnz = static_cast<std::int64_t>(v.size());
    torch::Tensor indices = torch::stack(
        {torch::tensor(r, torch::kLong).view({nnz}), torch::tensor(c, torch::kLong).view({nnz})});
    coo_ = torch::sparse_coo_tensor(indices, torch::tensor(v, torch::kFloat).view({nnz}),
                                    {rows_, cols_})
               .coalesce()
               .to(device);
  }
}

torch::Tensor SparseOperator::apply(const torch::Tensor& x) const {
  TORCH_CHECK(x.dim() == 2 && x.size(0) == cols_, "sparse operator: expected (", cols_,
              ", F), got ", x.sizes());
  if (coo_.defined()) return torch::mm(coo_, x);
  TORCH_CHECK(x.is_cpu() && x.scalar_type() == torch::kFloat,
              "sparse operator: built for the CPU, expects float32 CPU features");
  return SparseProduct::apply(x, reinterpret_cast<std::int64_t>(this));
}

torch::Tensor to_tensor(const geometry::ShapeStack& stack, const std::vector<std::int64_t>& indices,
                        const torch::Device& device) {
  const std::int64_t n = stack.num_points;
  torch::Tensor out =
      torch::empty({static_cast<std::int64_t>(indices.size()), n, 3}, torch::kFloat);
  float* dst = out.data_ptr<float>();
  for (std::size_t b = 0; b < indices.size(); ++b)
    std::copy_n(stack.data.data() + 3 * n * indices[b], 3 * n, dst + 3 * n * b);
  return out.to(device);
}

torch::Tensor to_tensor(const geometry::MatrixX3d& V, const torch::Device& device) {
  geometry::MatrixX3f Vf = V.cast<float>();
  return torch::from_blob(Vf.data(), {1, Vf.rows(), 3}, torch::kFloat).clone().to(device);
}

torch::Tensor matrix_to_tensor(const Eigen::MatrixXd& m, const torch::Device& device) {
  Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> f = m.cast<float>();
  return torch::from_blob(f.data(), {f.rows(), f.cols()}, torch::kFloat).clone().to(device);
}

torch::Tensor matrix_to_tensor_like(const Eigen::MatrixXd& m, const torch::Tensor& like) {
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> r = m;
  return torch::from_blob(r.data(), {r.rows(), r.cols()}, torch::kDouble)
      .clone()
      .to(like.device(), like.scalar_type());
}

Eigen::MatrixXd to_eigen(const torch::Tensor& matrix) {
  TORCH_CHECK(matrix.dim() == 2, "to_eigen: expected a 2-D tensor, got ", matrix.sizes());
  const torch::Tensor c = matrix.detach().to(torch::kCPU, torch::kDouble).contiguous();
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> m(c.size(0), c.size(1));
  std::copy_n(c.data_ptr<double>(), m.size(), m.data());
  return m;
}

geometry::MatrixX3d to_matrix(const torch::Tensor& shapes, std::int64_t b) {
  torch::Tensor row = shapes[b].to(torch::kCPU, torch::kDouble).contiguous();
  geometry::MatrixX3d V(row.size(0), 3);
  std::copy_n(row.data_ptr<double>(), V.size(), V.data());
  return V;
}

void write_sparse(torch::serialize::OutputArchive& archive, const std::string& key,
                  const SparseMatrixd& m) {
  std::vector<std::int64_t> rows, cols;
  std::vector<double> values;
  for (int r = 0; r < m.outerSize(); ++r)
    for (SparseMatrixd::InnerIterator it(m, r); it; ++it) {
      rows.push_back(it.row());
      cols.push_back(it.col());
      values.push_back(it.value());
    }
  torch::serialize::OutputArchive part;
  part.write("rows", torch::tensor(rows, torch::kLong));
  part.write("cols", torch::tensor(cols, torch::kLong));
  part.write("values", torch::tensor(values, torch::kDouble));
  part.write("shape", torch::tensor(std::vector<std::int64_t>{m.rows(), m.cols()}, torch::kLong));
  archive.write(key, part);
}

SparseMatrixd read_sparse(torch::serialize::InputArchive& archive, const std::string& key) {
  torch::serialize::InputArchive part;
  archive.read(key, part);
  torch::Tensor rows, cols, values, shape;
  part.read("rows", rows);
  part.read("cols", cols);
  part.read("values", values);
  part.read("shape", shape);
  rows = rows.contiguous();
  cols = cols.contiguous();
  values = values.to(torch::kDouble).contiguous();
  std::vector<Eigen::Triplet<double>> entries;
  for (std::int64_t k = 0; k < values.numel(); ++k)
    entries.emplace_back(rows.data_ptr<std::int64_t>()[k], cols.data_ptr<std::int64_t>()[k],
                         values.data_ptr<double>()[k]);
  SparseMatrixd m(shape[0].item<std::int64_t>(), shape[1].item<std::int64_t>());
  m.setFromTriplets(entries.begin(), entries.end());
  return m;
}

void write_mesh_part(torch::serialize::OutputArchive& archive, const std::string& key,
                     const geometry::TriMesh& mesh) {
  torch::serialize::OutputArchive part;
  geometry::MatrixX3d V = mesh.V;
  part.write("V", torch::from_blob(V.data(), {V.rows(), 3}, torch::kDouble).clone());
  Eigen::Matrix<std::int64_t, Eigen::Dynamic, 3, Eigen::RowMajor> F = mesh.F.cast<std::int64_t>();
  part.write("F", torch::from_blob(F.data(), {F.rows(), 3}, torch::kLong).clone());
  archive.write(key, part);
}

geometry::TriMesh read_mesh_part(torch::serialize::InputArchive& archive, const std::string& key) {
  torch::serialize::InputArchive part;
  archive.read(key, part);
  torch::Tensor V, F;
  part.read("V", V);
  part.read("F", F);
  V = V.to(torch::kDouble).contiguous();
  F = F.to(torch::kLong).contiguous();
  geometry::TriMesh mesh;
  mesh.V.resize(V.size(0), 3);
  std::copy_n(V.data_ptr<double>(), mesh.V.size(), mesh.V.data());
  mesh.F.resize(F.size(0), 3);
  for (std::int64_t k = 0; k < mesh.F.size(); ++k)
    mesh.F.data()[k] = static_cast<geometry::Index>(F.data_ptr<std::int64_t>()[k]);
  return mesh;
}

void write_hierarchy(torch::serialize::OutputArchive& archive, const MeshHierarchy& hierarchy) {
  torch::serialize::OutputArchive part;
  part.write("levels", torch::tensor(static_cast<std::int64_t>(hierarchy.num_levels())));
  for (int l = 0; l <= hierarchy.num_levels(); ++l) {
    write_mesh_part(part, "mesh" + std::to_string(l), hierarchy.meshes[l]);
    write_sparse(part, "laplacian" + std::to_string(l), hierarchy.laplacians[l]);
  }
  for (int l = 0; l < hierarchy.num_levels(); ++l) {
    write_sparse(part, "down" + std::to_string(l), hierarchy.down[l]);
    write_sparse(part, "up" + std::to_string(l), hierarchy.up[l]);
  }
  archive.write("hierarchy", part);
}

MeshHierarchy read_hierarchy(torch::serialize::InputArchive& archive) {
  torch::serialize::InputArchive part;
  archive.read("hierarchy", part);
  torch::Tensor levels_tensor;
  part.read("levels", levels_tensor);
  const int levels = static_cast<int>(levels_tensor.item<std::int64_t>());
  MeshHierarchy hierarchy;
  for (int l = 0; l <= levels; ++l) {
    hierarchy.meshes.push_back(read_mesh_part(part, "mesh" + std::to_string(l)));
    hierarchy.laplacians.push_back(read_sparse(part, "laplacian" + std::to_string(l)));
  }
  for (int l = 0; l < levels; ++l) {
    hierarchy.down.push_back(read_sparse(part, "down" + std::to_string(l)));
    hierarchy.up.push_back(read_sparse(part, "up" + std::to_string(l)));
  }
  return hierarchy;
}

void write_scalar(torch::serialize::OutputArchive& archive, const std::string& key, double value) {
  archive.write(key, torch::tensor(value, torch::kDouble));
}

double read_scalar(torch::serialize::InputArchive& archive, const std::string& key) {
  torch::Tensor t;
  archive.read(key, t);
  return t.item<double>();
}

void save_archive_atomically(const std::string& path, torch::serialize::OutputArchive& archive) {
  std::string bytes;
  archive.save_to([&bytes](const void* data, std::size_t size) {
    bytes.append(static_cast<const char*>(data), size);
    return size;
  });
  geometry::write_file_atomically(path, bytes);
}

}  // namespace arapd::learn
