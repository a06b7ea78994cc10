#include "learn/common/tensor_convert.h"

#include <gtest/gtest.h>

#include <random>

namespace arapd::learn {
namespace {

SparseMatrixd random_sparse(int rows, int cols, int max_per_row, std::mt19937& rng) {
  std::uniform_int_distribution<int> count(0, max_per_row), column(0, cols - 1);
  std::normal_distribution<double> value;
  std::vector<Eigen::Triplet<double>> entries;
  for (int r = 0; r < rows; ++r)
    for (int k = count(rng); k > 0; --k) entries.emplace_back(r, column(rng), value(rng));
  SparseMatrixd m(rows, cols);
  m.setFromTriplets(entries.begin(), entries.end());  // duplicates are summed
  return m;
}

// The operator's product equals the sparse product, and its gradient is the transpose product,
// on random matrices of awkward sizes (empty rows included).
TEST(SparseOperator, MatchesSparseProductAndItsTranspose) {
  std::mt19937 rng(5);
  for (auto [rows, cols, per_row, features] :
       {std::tuple{1, 1, 1, 1}, {7, 3, 2, 5}, {1000, 337, 9, 13}, {64, 1000, 1, 3}}) {
    const SparseMatrixd m = random_sparse(rows, cols, per_row, rng);
    const SparseOperator g(m, torch::kCPU);
    EXPECT_EQ(g.rows(), rows);
    EXPECT_EQ(g.cols(), cols);
    const torch::Tensor x = torch::randn({cols, features}, torch::requires_grad());
    const torch::Tensor y = g.apply(x);
    const Eigen::MatrixXd expected = m * to_eigen(x.detach());
    EXPECT_LT((to_eigen(y.detach()) - expected).cwiseAbs().maxCoeff(), 1e-4) << rows << "x" << cols;
    const torch::Tensor upstream = torch::randn({rows, features});
    (y * upstream).sum().backward();
    const Eigen::MatrixXd expected_grad = m.transpose() * to_eigen(upstream);
    EXPECT_LT((to_eigen(x.grad()) - expected_grad).cwiseAbs().maxCoeff(), 1e-4)
        << rows << "x" << cols;
  }
}

TEST(TensorConvert, SparseAndMeshRoundTripThroughAnArchive) {
  std::mt19937 rng(6);
  const SparseMatrixd m = random_sparse(30, 20, 4, rng);
  geometry::TriMesh mesh;
  mesh.V = geometry::MatrixX3d::Random(5, 3);
  mesh.F.resize(2, 3);
  mesh.F << 0, 1, 2, 2, 3, 4;
  torch::serialize::OutputArchive out;
  write_sparse(out, "m", m);
  write_mesh_part(out, "mesh", mesh);
  write_scalar(out, "s", 0.1 + 0.2);
  std::stringstream buffer;
  out.save_to(buffer);
  torch::serialize::InputArchive in;
  in.load_from(buffer);
  EXPECT_EQ((Eigen::MatrixXd(read_sparse(in, "m")) - Eigen::MatrixXd(m)).cwiseAbs().maxCoeff(),
            0.0);
  const geometry::TriMesh back = read_mesh_part(in, "mesh");
  EXPECT_EQ(back.V, mesh.V);
  EXPECT_EQ(back.F, mesh.F);
  EXPECT_EQ(read_scalar(in, "s"), 0.1 + 0.2);
}

}  // namespace
}  // namespace arapd::learn
