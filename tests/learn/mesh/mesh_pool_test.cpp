#include "learn/mesh/mesh_pool.h"

#include <gtest/gtest.h>

#include "geometry/mesh/icosphere.h"
#include "learn/mesh/mesh_hierarchy.h"

namespace arapd::learn {
namespace {

// Against SparseOperator's node-major product (the reference kernel's pooling), values and
// gradient, for the down- and up-sampling of a decimated sphere at awkward batch and channel
// counts.
TEST(MeshPool, MatchesSparseOperatorProductAndItsGradient) {
  torch::manual_seed(5);
  const MeshHierarchy h = build_mesh_hierarchy(geometry::icosphere(10), {4});
  for (const SparseMatrixd* m : {&h.down[0], &h.up[0]}) {
    const SparseOperator M(*m, torch::kCPU);
    for (int batch : {1, 3, 16})
      for (int channels : {1, 3, 16, 33}) {
        const torch::Tensor x0 = torch::randn({batch, M.cols(), channels});
        const torch::Tensor r = torch::randn({batch, M.rows(), channels});
        const torch::Tensor x_ref = x0.clone().requires_grad_(true);
        const torch::Tensor y_ref = M.apply(x_ref.permute({1, 0, 2}).reshape({M.cols(), -1}))
                                        .view({M.rows(), batch, channels})
                                        .permute({1, 0, 2});
        (y_ref * r).sum().backward();
        const torch::Tensor x = x0.clone().requires_grad_(true);
        const torch::Tensor y = mesh_pool(x, M);
        (y * r).sum().backward();
        EXPECT_LT((y - y_ref).abs().max().item<double>(),
                  1e-5 * (1 + y_ref.abs().max().item<double>()));
        EXPECT_LT((x.grad() - x_ref.grad()).abs().max().item<double>(),
                  1e-5 * (1 + x_ref.grad().abs().max().item<double>()));
      }
  }
}

TEST(MeshPool, RejectsWrongVertexCountNamingTheShape) {
  const MeshHierarchy h = build_mesh_hierarchy(geometry::icosphere(4), {2});
  const SparseOperator M(h.down[0], torch::kCPU);
  try {
    mesh_pool(torch::zeros({2, M.cols() + 1, 3}), M);
    FAIL() << "expected a c10::Error";
  } catch (const c10::Error& e) {
    EXPECT_NE(
        std::string(e.what_without_backtrace()).find("x must be (B, " + std::to_string(M.cols())),
        std::string::npos)
        << e.what_without_backtrace();
  }
}

}  // namespace
}  // namespace arapd::learn
