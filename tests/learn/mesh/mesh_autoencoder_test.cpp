#include "learn/mesh/mesh_autoencoder.h"

#include <gtest/gtest.h>

#include "geometry/mesh/icosphere.h"
#include "learn/common/tensor_convert.h"
#include "learn/learn_fixtures.h"

namespace arapd::learn {
namespace {

// Dense double reference of a Chebyshev convolution: sum_k T_k(L) X W_k + b.
Eigen::MatrixXd chebyshev_reference(const Eigen::MatrixXd& L, const Eigen::MatrixXd& X,
                                    const std::vector<Eigen::MatrixXd>& W,
                                    const Eigen::RowVectorXd& b) {
  Eigen::MatrixXd T_prev = X, T_cur = L * X;
  Eigen::MatrixXd Y = X * W[0];
  if (W.size() > 1) Y += T_cur * W[1];
  for (std::size_t k = 2; k < W.size(); ++k) {
    Eigen::MatrixXd T_next = 2.0 * L * T_cur - T_prev;
    Y += T_next * W[k];
    T_prev = T_cur;
    T_cur = T_next;
  }
  return Y.rowwise() + b;
}

TEST(ChebConv, MatchesDenseChebyshevPolynomialsForEveryBatchEntry) {
  torch::manual_seed(7);
  const geometry::TriMesh sphere = geometry::icosphere(3);  // 92 vertices
  const SparseMatrixd L = chebyshev_laplacian(sphere);
  const SparseOperator L_t(L, torch::kCPU);
  for (int K : {1, 2, 6}) {
    ChebConv conv(5, 7, K);
    torch::nn::init::normal_(conv->bias);
    const torch::Tensor x = torch::randn({L.rows(), 3, 5});  // (n, B, C_in)
    const torch::Tensor y = conv->forward(x, L_t);
    ASSERT_EQ(y.sizes(), (std::vector<std::int64_t>{L.rows(), 3, 7}));
    std::vector<Eigen::MatrixXd> W;
    for (int k = 0; k < K; ++k) W.push_back(to_eigen(conv->weight[k].detach()));
    const Eigen::RowVectorXd b = to_eigen(conv->bias.detach().view({1, -1}));
    for (int batch = 0; batch < 3; ++batch) {
      const Eigen::MatrixXd expected =
          chebyshev_reference(Eigen::MatrixXd(L), to_eigen(x.select(1, batch)), W, b);
      const Eigen::MatrixXd got = to_eigen(y.select(1, batch).detach());
      EXPECT_LT((expected - got).cwiseAbs().maxCoeff(), 1e-4 * (1 + expected.cwiseAbs().maxCoeff()))
          << "K = " << K << ", batch entry " << batch;
    }
  }
}

TEST(ReconstructionLoss, L1AndL2PerShape) {
  const torch::Tensor a = torch::zeros({2, 2, 3});
  torch::Tensor b = torch::zeros({2, 2, 3});
  b[0][0] = torch::tensor({3.0, 4.0, 0.0});  // shape 0, vertex 0 is 5 away
  const torch::Tensor l1 = reconstruction_loss(a, b, ReconstructionLoss::kL1);
  const torch::Tensor l2 = reconstruction_loss(a, b, ReconstructionLoss::kL2);
  EXPECT_NEAR(l1[0].item<double>(), 7.0 / 6.0, 1e-6);
  EXPECT_NEAR(l2[0].item<double>(), 25.0 / 2.0, 1e-5);
  EXPECT_EQ(l1[1].item<double>(), 0.0);
  EXPECT_EQ(l2[1].item<double>(), 0.0);
}

TEST(VertexStatistics, MeanStdAndFloor) {
  torch::Tensor shapes = torch::zeros({2, 3, 3});
  shapes[1][0][0] = 2.0;
  auto [mean, std] = vertex_statistics(shapes);
  EXPECT_NEAR(mean[0][0].item<double>(), 1.0, 1e-7);
  EXPECT_NEAR(std[0][0].item<double>(), 1.0, 1e-7);
  EXPECT_GT(std[1][1].item<double>(), 0.0);  // a vertex that never moves is floored, not 0
}

class MeshAutoencoderOverfit : public ::testing::TestWithParam<AutoencoderArchitecture> {};

// A handful of shapes is learnt almost exactly (issue "Stage I": the AE overfits a handful of
// shapes below a threshold). The human shapes are 1.7 m tall and differ by poses of tens of
// centimetres; the threshold is 1 cm mean per-vertex distance after 500 steps.
TEST_P(MeshAutoencoderOverfit, FourShapesBelowOneCentimetre) {
  torch::set_num_threads(2);
  torch::manual_seed(1);
  const geometry::ShapeCollection& data = testing::small_human();
  const torch::Tensor shapes = to_tensor(data.shapes, {0, 1, 2, 3}, torch::kCPU);
  AutoencoderConfig config;
  config.architecture = GetParam();
  config.latent_dim = 8;
  config.channels = {16, 16};
  config.pooling = {4, 4};
  config.cheb_k = 3;
  config.mlp_hidden = 64;
  const MeshHierarchy hierarchy = build_mesh_hierarchy(
      data.template_mesh, config.architecture == AutoencoderArchitecture::kChebyshev
                              ? config.pooling
                              : std::vector<int>{});
  auto [mean, std] = vertex_statistics(shapes);
  MeshAutoencoder ae(config, hierarchy, mean, std, torch::kCPU);
  const double initial = reconstruction_loss(ae->forward(shapes), shapes, ReconstructionLoss::kL2)
                             .mean()
                             .item<double>();
  torch::optim::Adam optimizer(ae->parameters(), torch::optim::AdamOptions(2e-3));
  for (int step = 0; step < 500; ++step) {
    optimizer.zero_grad();
    torch::Tensor loss =
        reconstruction_loss(ae->forward(shapes), shapes, ReconstructionLoss::kL1).mean();
    loss.backward();
    optimizer.step();
  }
  torch::NoGradGuard no_grad;
  const torch::Tensor error = (ae->forward(shapes) - shapes).norm(2, 2);  // (B, n) distances
  const double mean_error = error.mean().item<double>();
  EXPECT_LT(mean_error, 0.01) << "initial mean squared error " << initial;
  // encode/decode shapes
  EXPECT_EQ(ae->encode(shapes).sizes(), (std::vector<std::int64_t>{4, 8}));
  EXPECT_EQ(ae->decode(torch::zeros({2, 8})).sizes(),
            (std::vector<std::int64_t>{2, shapes.size(1), 3}));
}

INSTANTIATE_TEST_SUITE_P(Architectures, MeshAutoencoderOverfit,
                         ::testing::Values(AutoencoderArchitecture::kChebyshev,
                                           AutoencoderArchitecture::kMlp),
                         [](const auto& info) {
                           return info.param == AutoencoderArchitecture::kChebyshev ? "chebyshev"
                                                                                    : "mlp";
                         });

// The two kernels (autoencoder.kernel) read the same parameters and agree to float rounding:
// codes, decodings and every parameter's gradient of the training loss.
TEST(MeshAutoencoder, FusedKernelMatchesReference) {
  const geometry::ShapeCollection& data = testing::small_human();
  const torch::Tensor shapes = to_tensor(data.shapes, {0, 1, 2, 3, 4}, torch::kCPU);
  AutoencoderConfig config;
  config.latent_dim = 8;
  config.channels = {16, 16, 32};
  config.pooling = {4, 4, 2};
  config.cheb_k = 6;
  const MeshHierarchy hierarchy = build_mesh_hierarchy(data.template_mesh, config.pooling);
  auto [mean, std] = vertex_statistics(shapes);
  std::vector<std::vector<torch::Tensor>> grads;
  std::vector<torch::Tensor> outputs;
  for (AutoencoderKernel kernel : {AutoencoderKernel::kReference, AutoencoderKernel::kFused}) {
    config.kernel = kernel;
    torch::manual_seed(2);
    MeshAutoencoder ae(config, hierarchy, mean, std, torch::kCPU);
    const torch::Tensor z = ae->encode(shapes);
    const torch::Tensor y = ae->decode(z);
    reconstruction_loss(y, shapes, ReconstructionLoss::kL1).mean().backward();
    outputs.push_back(z.detach());
    outputs.push_back(y.detach());
    grads.emplace_back();
    for (const auto& p : ae->parameters()) grads.back().push_back(p.grad().clone());
  }
  for (int i = 0; i < 2; ++i) {
    const double scale = outputs[i].abs().max().item<double>();
    EXPECT_LT((outputs[i + 2] - outputs[i]).abs().max().item<double>(), 1e-5 * scale) << i;
  }
  for (std::size_t p = 0; p < grads[0].size(); ++p) {
    const double scale = grads[0][p].abs().max().item<double>();
    EXPECT_LT((grads[1][p] - grads[0][p]).abs().max().item<double>(), 1e-4 * scale)
        << "parameter " << p;
  }
}

TEST(MeshAutoencoder, RejectsWrongVertexCount) {
  const geometry::ShapeCollection& data = testing::small_human();
  AutoencoderConfig config;
  config.channels = {8};
  config.pooling = {4};
  const MeshHierarchy hierarchy = build_mesh_hierarchy(data.template_mesh, config.pooling);
  const auto n = data.template_mesh.V.rows();
  MeshAutoencoder ae(config, hierarchy, torch::zeros({n, 3}), torch::ones({n, 3}), torch::kCPU);
  EXPECT_THROW(ae->encode(torch::zeros({1, n + 1, 3})), c10::Error);
  EXPECT_THROW(ae->decode(torch::zeros({1, config.latent_dim + 1})), c10::Error);
}

}  // namespace
}  // namespace arapd::learn
