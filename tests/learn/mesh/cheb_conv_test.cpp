#include "learn/mesh/cheb_conv.h"

#include <gtest/gtest.h>

#include <limits>
#include <random>
#include <string>

#include "geometry/mesh/icosphere.h"
#include "learn/mesh/mesh_autoencoder.h"
#include "learn/mesh/mesh_hierarchy.h"

namespace arapd::learn {
namespace {

// -D^{-1/2} A D^{-1/2} of a random symmetric graph on n vertices (about `degree` neighbours
// each), like chebyshev_laplacian of a mesh; n = 1 gives the empty 1 x 1 operator.
SparseMatrixd random_laplacian(int n, int degree, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::vector<std::vector<int>> ring(n);
  for (int i = 0; i < n; ++i)
    for (int e = 0; e < degree / 2 && n > 1; ++e) {
      const int j = static_cast<int>(rng() % n);
      if (j == i || std::find(ring[i].begin(), ring[i].end(), j) != ring[i].end()) continue;
      ring[i].push_back(j);
      ring[j].push_back(i);
    }
  std::vector<Eigen::Triplet<double>> entries;
  for (int i = 0; i < n; ++i)
    for (int j : ring[i])
      entries.emplace_back(i, j, -1.0 / std::sqrt(double(ring[i].size() * ring[j].size())));
  SparseMatrixd L(n, n);
  L.setFromTriplets(entries.begin(), entries.end());
  return L;
}

// The reference: ChebConvImpl::forward (node-major LibTorch ops) and torch::elu.
torch::Tensor reference(ChebConv& conv, const torch::Tensor& x, const SparseOperator& L,
                        ChebActivation activation) {
  torch::Tensor y = conv->forward(x.permute({1, 0, 2}), L).permute({1, 0, 2});
  return activation == ChebActivation::kElu ? torch::elu(y) : y;
}

// max |a - b| over max |b|: the relative error of a whole tensor.
double relative_error(const torch::Tensor& a, const torch::Tensor& b) {
  const double scale = b.abs().max().item<double>();
  return (a - b).abs().max().item<double>() / std::max(scale, 1e-30);
}

struct Case {
  int n, batch, c_in, c_out, K;
  ChebActivation activation;
  bool input_grad;
  std::string name() const {
    return "n " + std::to_string(n) + " B " + std::to_string(batch) + " C " + std::to_string(c_in) +
           "->" + std::to_string(c_out) + " K " + std::to_string(K) +
           (activation == ChebActivation::kElu ? " elu" : "") + (input_grad ? " dx" : "");
  }
};

// Forward and all gradients against the reference on fresh random inputs, 1e-5 relative.
void check_against_reference(const Case& c, const SparseMatrixd& laplacian) {
  const SparseOperator L(laplacian, torch::kCPU);
  ChebConv conv(c.c_in, c.c_out, c.K);
  {
    torch::NoGradGuard no_grad;
    conv->bias.normal_();
  }
  const torch::Tensor x0 = torch::randn({c.batch, c.n, c.c_in});
  const torch::Tensor r = torch::randn({c.batch, c.n, c.c_out});  // d loss / d y
  const torch::Tensor x_ref = x0.clone().requires_grad_(c.input_grad);
  const torch::Tensor y_ref = reference(conv, x_ref, L, c.activation);
  (y_ref * r).sum().backward();
  const torch::Tensor dw_ref = conv->weight.grad().clone(), db_ref = conv->bias.grad().clone();
  conv->zero_grad();
  const torch::Tensor x = x0.clone().requires_grad_(c.input_grad);
  const torch::Tensor y = cheb_conv(x, conv->weight, conv->bias, L, c.activation);
  ASSERT_EQ(y.sizes(), y_ref.sizes()) << c.name();
  (y * r).sum().backward();
  EXPECT_LT(relative_error(y, y_ref), 1e-5) << c.name();
  EXPECT_LT(relative_error(conv->weight.grad(), dw_ref), 1e-5) << c.name();
  EXPECT_LT(relative_error(conv->bias.grad(), db_ref), 1e-5) << c.name();
  if (c.input_grad)
    EXPECT_LT(relative_error(x.grad(), x_ref.grad()), 1e-5) << c.name();
  else
    EXPECT_FALSE(x.grad().defined()) << c.name();
}

TEST(ChebConvFused, MatchesReferenceOnAwkwardSizes) {
  torch::manual_seed(11);
  const SparseMatrixd sphere = chebyshev_laplacian(geometry::icosphere(10));  // 1002 vertices
  for (const SparseMatrixd& L : {random_laplacian(1, 6, 1), random_laplacian(7, 4, 2), sphere})
    for (int batch : {1, 3, 16})
      for (auto [c_in, c_out] :
           {std::pair{3, 16}, std::pair{16, 3}, std::pair{5, 7}, std::pair{33, 9}})
        for (int K : {1, 2, 6})
          for (ChebActivation a : {ChebActivation::kNone, ChebActivation::kElu})
            for (bool input_grad : {true, false})
              check_against_reference(
                  {static_cast<int>(L.rows()), batch, c_in, c_out, K, a, input_grad}, L);
}

// A random n x m resampling: rows of 0 to 3 positive weights (not summing to one, so a bias
// moved through it would show), like an up-sampling's barycentric rows.
SparseMatrixd random_resampling(int n, int m, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> weight(0.1, 1.0);
  std::vector<Eigen::Triplet<double>> entries;
  for (int i = 0; i < n; ++i)
    for (int e = static_cast<int>(rng() % 4); e > 0; --e)
      entries.emplace_back(i, static_cast<int>(rng() % m), weight(rng));
  SparseMatrixd U(n, m);
  U.setFromTriplets(entries.begin(), entries.end());
  return U;
}

// y and all gradients of `fused` (x -> y) against `composed` (x -> y) on one random input.
template <class Fused, class Composed>
void check_fusion(const std::string& name, ChebConv& conv, const torch::Tensor& x0, bool input_grad,
                  Fused fused, Composed composed) {
  const torch::Tensor x_ref = x0.clone().requires_grad_(input_grad);
  const torch::Tensor y_ref = composed(x_ref);
  const torch::Tensor r = torch::randn_like(y_ref);
  (y_ref * r).sum().backward();
  const torch::Tensor dw_ref = conv->weight.grad().clone(), db_ref = conv->bias.grad().clone();
  conv->zero_grad();
  const torch::Tensor x = x0.clone().requires_grad_(input_grad);
  const torch::Tensor y = fused(x);
  ASSERT_EQ(y.sizes(), y_ref.sizes()) << name;
  (y * r).sum().backward();
  EXPECT_LT(relative_error(y, y_ref), 1e-5) << name;
  EXPECT_LT(relative_error(conv->weight.grad(), dw_ref), 1e-5) << name;
  EXPECT_LT(relative_error(conv->bias.grad(), db_ref), 1e-5) << name;
  if (input_grad) {
    EXPECT_LT(relative_error(x.grad(), x_ref.grad()), 1e-5) << name;
  }
  conv->zero_grad();
}

// cheb_conv_upsampled(x) = conv(U x): the reference convolution of the reference pooling.
TEST(ChebConvFused, UpsampledMatchesUpsamplingThenConvolution) {
  torch::manual_seed(13);
  const MeshHierarchy h = build_mesh_hierarchy(geometry::icosphere(10), {4});
  const std::vector<std::pair<SparseMatrixd, SparseMatrixd>> levels = {
      {h.up[0], h.laplacians[0]},                               // 1002 <- 251
      {random_resampling(7, 3, 4), random_laplacian(7, 4, 6)},  // empty rows, repeats
      {random_resampling(1, 2, 5), random_laplacian(1, 6, 7)}};
  for (const auto& [up_matrix, laplacian] : levels) {
    const SparseOperator U(up_matrix, torch::kCPU), L(laplacian, torch::kCPU);
    for (int batch : {1, 3, 16})
      for (auto [c_in, c_out] : {std::pair{16, 16}, std::pair{32, 16}, std::pair{5, 7}})
        for (int K : {1, 2, 6})
          for (ChebActivation a : {ChebActivation::kNone, ChebActivation::kElu}) {
            ChebConv conv(c_in, c_out, K);
            {
              torch::NoGradGuard no_grad;
              conv->bias.normal_();
            }
            const std::string name = "up " + std::to_string(U.rows()) + " <- " +
                                     std::to_string(U.cols()) + " B " + std::to_string(batch) +
                                     " C " + std::to_string(c_in) + "->" + std::to_string(c_out) +
                                     " K " + std::to_string(K);
            check_fusion(
                name, conv, torch::randn({batch, U.cols(), c_in}), /*input_grad=*/true,
                [&](const torch::Tensor& x) {
                  return cheb_conv_upsampled(x, conv->weight, conv->bias, U, L, a);
                },
                [&](const torch::Tensor& x) {
                  const torch::Tensor ux = U.apply(x.permute({1, 0, 2}).reshape({U.cols(), -1}))
                                               .view({U.rows(), batch, c_in});
                  return reference(conv, ux.permute({1, 0, 2}), L, a);
                });
          }
  }
}

// cheb_conv_selected(x) = D conv(x) for D the selection: the reference convolution's rows.
TEST(ChebConvFused, SelectedMatchesConvolutionThenSelection) {
  torch::manual_seed(17);
  const MeshHierarchy h = build_mesh_hierarchy(geometry::icosphere(10), {4});
  const std::optional<VertexSelection> coma =
      vertex_selection(SparseOperator(h.down[0], torch::kCPU));
  ASSERT_TRUE(coma.has_value());
  ASSERT_EQ(static_cast<Eigen::Index>(coma->rows.size()), h.down[0].rows());
  EXPECT_FALSE(vertex_selection(SparseOperator(h.up[0], torch::kCPU)).has_value());
  const std::vector<std::pair<VertexSelection, SparseMatrixd>> levels = {
      {*coma, h.laplacians[0]},
      {VertexSelection{{6, 0, 3, 3}}, random_laplacian(7, 4, 8)},  // unsorted, a row twice
      {VertexSelection{{0}}, random_laplacian(1, 6, 9)}};
  for (const auto& [selection, laplacian] : levels) {
    const SparseOperator L(laplacian, torch::kCPU);
    const torch::Tensor rows =
        torch::tensor(std::vector<std::int64_t>(selection.rows.begin(), selection.rows.end()));
    for (int batch : {1, 3, 16})
      for (auto [c_in, c_out] : {std::pair{3, 16}, std::pair{16, 16}, std::pair{33, 9}})
        for (int K : {1, 2, 6})
          for (bool input_grad : {true, false}) {
            const ChebActivation a = ChebActivation::kElu;
            ChebConv conv(c_in, c_out, K);
            const std::string name = "keep " + std::to_string(selection.rows.size()) + " of " +
                                     std::to_string(L.rows()) + " B " + std::to_string(batch) +
                                     " C " + std::to_string(c_in) + "->" + std::to_string(c_out) +
                                     " K " + std::to_string(K) + (input_grad ? " dx" : "");
            check_fusion(
                name, conv, torch::randn({batch, L.rows(), c_in}), input_grad,
                [&](const torch::Tensor& x) {
                  return cheb_conv_selected(x, conv->weight, conv->bias, L, selection, a);
                },
                [&](const torch::Tensor& x) {
                  return reference(conv, x, L, a).index_select(1, rows);
                });
          }
  }
}

// Each shape is computed by one thread and the weight gradients are summed in batch order, so
// the results are the same bit for bit at any thread count; also where few channels run shapes
// side by side (3 -> 16, 16 -> 3), in groups that depend on the thread's range of shapes.
TEST(ChebConvFused, SameBitsAtOneAndTwoThreads) {
  const SparseOperator L(chebyshev_laplacian(geometry::icosphere(12)), torch::kCPU);
  torch::manual_seed(3);
  for (auto [c_in, c_out] : {std::pair{16, 16}, std::pair{3, 16}, std::pair{16, 3}})
    for (int batch : {16, 13}) {
      ChebConv conv(c_in, c_out, 6);
      const torch::Tensor x0 = torch::randn({batch, L.rows(), c_in});
      std::vector<torch::Tensor> results;
      for (int threads : {1, 2}) {
        torch::set_num_threads(threads);
        conv->zero_grad();
        const torch::Tensor x = x0.clone().requires_grad_(true);
        const torch::Tensor y = cheb_conv(x, conv->weight, conv->bias, L, ChebActivation::kElu);
        y.square().sum().backward();
        results.insert(results.end(), {y, x.grad(), conv->weight.grad().clone()});
      }
      torch::set_num_threads(1);
      for (int i = 0; i < 3; ++i)
        EXPECT_TRUE(torch::equal(results[i], results[i + 3]))
            << i << " C " << c_in << "->" << c_out << " B " << batch;
    }
}

template <class F>
std::string error_of(F f) {
  try {
    f();
  } catch (const c10::Error& e) {
    return e.what_without_backtrace();
  }
  return "";
}

TEST(ChebConvFused, RejectsBadShapesAndNonFiniteInputNamingTheTensor) {
  const SparseOperator L(random_laplacian(7, 4, 5), torch::kCPU);
  ChebConv conv(3, 4, 2);
  const auto w = conv->weight, b = conv->bias;
  const ChebActivation a = ChebActivation::kElu;
  EXPECT_NE(error_of([&] {
              cheb_conv(torch::zeros({2, 8, 3}), w, b, L, a);
            }).find("x must be"),
            std::string::npos);
  EXPECT_NE(error_of([&] {
              cheb_conv(torch::zeros({2, 7, 5}), w, b, L, a);
            }).find("weight"),
            std::string::npos);
  EXPECT_NE(error_of([&] {
              cheb_conv(torch::zeros({2, 7, 3}), w, torch::zeros({5}), L, a);
            }).find("bias must be (4)"),
            std::string::npos);
  EXPECT_NE(error_of([&] {
              cheb_conv(torch::zeros({2, 7, 3}, torch::kDouble), w, b, L, a);
            }).find("float32"),
            std::string::npos);
  torch::Tensor x = torch::zeros({2, 7, 3});
  x[1][4][2] = std::numeric_limits<float>::quiet_NaN();
  const std::string message = error_of([&] { cheb_conv(x, w, b, L, a); });
  EXPECT_NE(message.find("x [2, 7, 3]"), std::string::npos) << message;
  EXPECT_NE(message.find("shape 1, vertex 4, channel 2"), std::string::npos) << message;
  // Unchecked, a NaN only propagates (the training loop's loss check reports it).
  EXPECT_TRUE(torch::isnan(cheb_conv(x, w, b, L, a, /*check_finite=*/false)).any().item<bool>());

  // The fused resamplings name what does not fit: x against the coarse level, the up-sampling
  // against the Laplacian, a selected vertex outside the level; the selection checks finiteness.
  const SparseOperator up(random_resampling(7, 3, 1), torch::kCPU);
  const SparseOperator bad_up(random_resampling(6, 3, 1), torch::kCPU);
  EXPECT_NE(error_of([&] {
              cheb_conv_upsampled(torch::zeros({2, 7, 3}), w, b, up, L, a);
            }).find("x must be (B, 3, C_in) for this up-sampling's coarse level"),
            std::string::npos);
  EXPECT_NE(error_of([&] {
              cheb_conv_upsampled(torch::zeros({2, 3, 3}), w, b, bad_up, L, a);
            }).find("the up-sampling has 6 rows, the Laplacian 7"),
            std::string::npos);
  EXPECT_NE(error_of([&] {
              cheb_conv_selected(torch::zeros({2, 7, 3}), w, b, L, VertexSelection{{1, 7}}, a);
            }).find("selected vertex 7 is outside the level's 7 vertices"),
            std::string::npos);
  EXPECT_NE(error_of([&] {
              cheb_conv_selected(x, w, b, L, VertexSelection{{1, 2}}, a);
            }).find("shape 1, vertex 4, channel 2"),
            std::string::npos);
}

}  // namespace
}  // namespace arapd::learn
