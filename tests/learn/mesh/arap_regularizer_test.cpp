#include "learn/mesh/arap_regularizer.h"

#include <gtest/gtest.h>

#include <functional>
#include <random>

#include <Eigen/Eigenvalues>

#include "geometry/core/random_shapes.h"
#include "geometry/kernels/arap_hessian.h"
#include "geometry/mesh/icosphere.h"
#include "learn/common/tensor_convert.h"
#include "learn/mesh/mesh_autoencoder.h"

namespace arapd::learn {
namespace {

struct Fixture {
  geometry::TriMesh mesh;
  geometry::Adjacency adj;
  torch::Tensor p, edges;
};

// A deformed icosphere (92 vertices) so rings are irregular, as on decoded shapes.
Fixture make_fixture(int frequency = 3) {
  Fixture f;
  std::mt19937_64 rng(9);
  f.mesh = geometry::icosphere(frequency);
  f.mesh.V = geometry::smooth_deform(f.mesh.V, rng, 0.2);
  f.adj = geometry::adjacency(f.mesh.F, static_cast<geometry::Index>(f.mesh.V.rows()));
  geometry::MatrixX3d V = f.mesh.V;
  f.p = torch::from_blob(V.data(), {V.rows(), 3}, torch::kDouble).clone();
  f.edges = directed_edges(f.adj, torch::kCPU);
  return f;
}

// Largest difference between grad (the autograd gradient of loss() with respect to x) and
// central differences of loss(), over every `stride`-th entry of x (changed in place, restored).
double largest_gradient_error(const std::function<double()>& loss, torch::Tensor& x,
                              const torch::Tensor& grad, int stride) {
  torch::NoGradGuard no_grad;
  const double h = 1e-6;
  torch::Tensor flat = x.view({-1});
  double worst = 0.0;
  for (std::int64_t k = 0; k < flat.numel(); k += stride) {
    const double keep = flat[k].item<double>();
    flat[k] = keep + h;
    const double plus = loss();
    flat[k] = keep - h;
    const double minus = loss();
    flat[k] = keep;
    worst = std::max(worst, std::abs((plus - minus) / (2 * h) - grad.view({-1})[k].item<double>()));
  }
  return worst;
}

// The gather/scatter H equals J^T Hbar J with geometry's sparse Hbar (the CPU reference).
TEST(ArapLatentHessian, EqualsJtHbarJOfTheGeometryReference) {
  const Fixture f = make_fixture();
  torch::manual_seed(1);
  for (int d : {1, 7, 16}) {
    const torch::Tensor J = torch::randn({f.p.size(0) * 3, d}, torch::kDouble);
    const Eigen::MatrixXd expected =
        to_eigen(J).transpose() * (geometry::arap_hessian(f.mesh.V, f.adj) * to_eigen(J));
    const Eigen::MatrixXd got = to_eigen(arap_latent_hessian(f.p, J, f.edges));
    EXPECT_LT((got - expected).cwiseAbs().maxCoeff(), 1e-9 * expected.cwiseAbs().maxCoeff())
        << "d = " << d;
  }
}

// Columns of J that move the decoded mesh rigidly (translations, infinitesimal rotations
// w x p_i) cost nothing; a stretch costs clearly more than nothing.
TEST(NormalizedArapRegularizer, RigidDecoderIsFreeAndStretchingIsNot) {
  const Fixture f = make_fixture();
  const auto n = f.p.size(0);
  torch::Tensor rigid = torch::zeros({n, 3, 6}, torch::kDouble);
  for (int c = 0; c < 3; ++c) rigid.select(2, c).select(1, c).fill_(1.0);  // translations
  for (int c = 0; c < 3; ++c) {
    torch::Tensor w = torch::zeros({3}, torch::kDouble);
    w[c] = 1.0;
    rigid.select(2, 3 + c).copy_(torch::cross(w.expand({n, 3}), f.p, 1));  // rotations
  }
  const torch::Tensor J_rigid = rigid.reshape({3 * n, 6});
  const double l_rigid = normalized_arap_regularizer(f.p, J_rigid, f.edges).item<double>();
  EXPECT_LT(std::abs(l_rigid), 1e-8);
  torch::Tensor stretch = torch::zeros({n, 3, 2}, torch::kDouble);
  stretch.select(2, 0).select(1, 0).copy_(f.p.select(1, 0));           // scale x
  stretch.select(2, 1).select(1, 1).copy_(f.p.select(1, 1).square());  // bend y
  const double l_stretch =
      normalized_arap_regularizer(f.p, stretch.reshape({3 * n, 2}), f.edges).item<double>();
  EXPECT_GT(l_stretch, 0.05);
}

// Rescaling (or any invertible map of) the latent space leaves l_reg unchanged:
// J -> J A gives trace((A^T J^T J A)^-1 A^T H A) = trace((J^T J)^-1 H).
TEST(NormalizedArapRegularizer, InvariantToLinearMapsOfTheLatent) {
  const Fixture f = make_fixture();
  torch::manual_seed(2);
  const torch::Tensor J = torch::randn({f.p.size(0) * 3, 5}, torch::kDouble);
  const torch::Tensor A = torch::randn({5, 5}, torch::kDouble) + 3 * torch::eye(5, torch::kDouble);
  const double base = normalized_arap_regularizer(f.p, J, f.edges, 1e-12).item<double>();
  const double scaled = normalized_arap_regularizer(f.p, 1e3 * J, f.edges, 1e-12).item<double>();
  const double mapped =
      normalized_arap_regularizer(f.p, J.matmul(A), f.edges, 1e-12).item<double>();
  EXPECT_GT(base, 0.0);
  EXPECT_NEAR(scaled, base, 1e-8 * base);
  EXPECT_NEAR(mapped, base, 1e-7 * base);
}

// Gradients with respect to J and to the decoded positions p (through e_ij and C_i^+) match
// central finite differences.
TEST(NormalizedArapRegularizer, GradientMatchesFiniteDifferences) {
  const Fixture f = make_fixture(2);  // 42 vertices: small enough to difference every entry
  torch::manual_seed(3);
  torch::Tensor J = torch::randn({f.p.size(0) * 3, 3}, torch::kDouble).requires_grad_(true);
  torch::Tensor p = f.p.clone().requires_grad_(true);
  normalized_arap_regularizer(p, J, f.edges, 1e-3).backward();
  const torch::Tensor grad_J = J.grad().clone(), grad_p = p.grad().clone();
  const auto loss = [&] {
    return normalized_arap_regularizer(p, J, f.edges, 1e-3).item<double>();
  };
  EXPECT_LT(largest_gradient_error(loss, J, grad_J, 7),
            1e-5 * (1 + grad_J.abs().max().item<double>()))
      << "dl/dJ";
  EXPECT_LT(largest_gradient_error(loss, p, grad_p, 7),
            1e-5 * (1 + grad_p.abs().max().item<double>()))
      << "dl/dp";
}

// A decoder that only rotates and translates a template (z = angle, axis fixed, plus a shift)
// gives l_reg near 0 through the finite-difference Jacobian; one that stretches does not.
TEST(DecoderJacobian, RigidDecoderHasNearZeroRegularizerAndLinearDecoderIsExact) {
  const Fixture f = make_fixture();
  const torch::Tensor template_p = f.p;
  auto rigid = [&](const torch::Tensor& z) {  // z: (B, 2): rotation about z by z0, shift z1
    const torch::Tensor c = torch::cos(z.select(1, 0)), s = torch::sin(z.select(1, 0));
    const torch::Tensor x = template_p.select(1, 0), y = template_p.select(1, 1);
    const torch::Tensor X = c.unsqueeze(1) * x - s.unsqueeze(1) * y + z.select(1, 1).unsqueeze(1);
    const torch::Tensor Y = s.unsqueeze(1) * x + c.unsqueeze(1) * y;
    return torch::stack({X, Y, template_p.select(1, 2).expand_as(X)}, 2);
  };
  const torch::Tensor z = torch::tensor({0.3, -0.2}, torch::kDouble);
  auto [p, J] = decoder_jacobian(rigid, z, torch::eye(2, torch::kDouble), 1e-5);
  EXPECT_EQ(J.sizes(), (std::vector<std::int64_t>{3 * f.p.size(0), 2}));
  EXPECT_LT(normalized_arap_regularizer(p, J, f.edges).item<double>(), 1e-8);
  // A linear decoder m(z) = p0 + A z: forward differences give A exactly (up to rounding), and
  // a stretching A costs clearly more than nothing.
  const auto n = f.p.size(0);
  torch::Tensor A = torch::zeros({n, 3, 2}, torch::kDouble);
  A.select(2, 0).select(1, 0).copy_(template_p.select(1, 0));
  A.select(2, 1).select(1, 2).copy_(template_p.select(1, 2).square());
  auto linear = [&](const torch::Tensor& codes) {
    return template_p.unsqueeze(0) + torch::einsum("ncd,bd->bnc", {A, codes});
  };
  auto [p2, J2] = decoder_jacobian(linear, z, torch::eye(2, torch::kDouble), 1e-3);
  EXPECT_LT((J2 - A.reshape({3 * n, 2})).abs().max().item<double>(), 1e-9);
  EXPECT_GT(normalized_arap_regularizer(p2, J2, f.edges).item<double>(), 0.05);
}

// Stage II's use: l_reg of a mesh decoder at a code, with k random directions, gives every
// decoder weight a finite gradient (through J and through p = m(z)).
TEST(DecoderJacobian, GradientReachesTheMeshDecoder) {
  const Fixture f = make_fixture(2);
  torch::manual_seed(4);
  AutoencoderConfig config;
  config.latent_dim = 6;
  config.channels = {8};
  config.pooling = {2};
  config.cheb_k = 3;
  const MeshHierarchy hierarchy = build_mesh_hierarchy(f.mesh, config.pooling);
  const auto n = f.p.size(0);
  MeshAutoencoder ae(config, hierarchy, f.p.to(torch::kFloat), torch::full({n, 3}, 0.1),
                     torch::kCPU);
  const torch::Tensor directions = torch::nn::functional::normalize(
      torch::randn({6, 3}), torch::nn::functional::NormalizeFuncOptions().dim(0));
  auto [p, J] = decoder_jacobian([&](const torch::Tensor& z) { return ae->decode(z); },
                                 torch::randn({6}), directions, 1e-2);
  const torch::Tensor l_reg = normalized_arap_regularizer(p, J, f.edges, 1e-6);
  EXPECT_GT(l_reg.item<double>(), 0.0);
  l_reg.backward();
  int with_gradient = 0, decoder_parameters = 0;
  for (const auto& item : ae->named_parameters()) {
    if (item.key().rfind("decoder", 0) != 0) continue;
    ++decoder_parameters;
    ASSERT_TRUE(item.value().grad().defined()) << item.key();
    EXPECT_TRUE(torch::isfinite(item.value().grad()).all().item<bool>()) << item.key();
    with_gradient += item.value().grad().abs().sum().item<double>() > 0;
  }
  EXPECT_GT(decoder_parameters, 0);
  EXPECT_EQ(with_gradient, decoder_parameters);
}

// ARAPReg's l_reg is sum_i sqrt(lambda_i(H)) of H = J^T Hbar J: checked against the eigenvalues
// of the dense J^T Hbar J of geometry's CPU reference (Eigen, double precision).
TEST(ArapRegRegularizer, IsTheSumOfSquareRootEigenvaluesOfTheReference) {
  const Fixture f = make_fixture();
  torch::manual_seed(5);
  for (int d : {1, 4, 9}) {
    const torch::Tensor J = torch::randn({f.p.size(0) * 3, d}, torch::kDouble);
    const Eigen::MatrixXd H =
        to_eigen(J).transpose() * (geometry::arap_hessian(f.mesh.V, f.adj) * to_eigen(J));
    const Eigen::VectorXd lambda =
        Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(0.5 * (H + H.transpose())).eigenvalues();
    const double expected = lambda.cwiseMax(0.0).cwiseSqrt().sum();
    EXPECT_NEAR(arapreg_regularizer(f.p, J, f.edges).item<double>(), expected, 1e-9 * expected)
        << "d = " << d;
  }
}

// Unlike the normalized form it is not invariant to the latent scale: J -> s J scales it by s,
// so the baseline's term also shrinks the decoder's latent Jacobian. Rigid columns cost ~0.
TEST(ArapRegRegularizer, ScalesWithTheJacobianAndRigidMotionIsFree) {
  const Fixture f = make_fixture();
  torch::manual_seed(6);
  const torch::Tensor J = torch::randn({f.p.size(0) * 3, 5}, torch::kDouble);
  const double base = arapreg_regularizer(f.p, J, f.edges).item<double>();
  EXPECT_GT(base, 0.0);
  EXPECT_NEAR(arapreg_regularizer(f.p, 3.0 * J, f.edges).item<double>(), 3.0 * base, 1e-9 * base);
  const auto n = f.p.size(0);
  torch::Tensor rigid = torch::zeros({n, 3, 4}, torch::kDouble);
  for (int c = 0; c < 3; ++c) rigid.select(2, c).select(1, c).fill_(1.0);  // translations
  rigid.select(2, 3).copy_(torch::cross(
      torch::tensor({0.0, 0.0, 1.0}, torch::kDouble).expand({n, 3}), f.p, 1));  // rotation about z
  const double l_rigid =
      arapreg_regularizer(f.p, rigid.reshape({3 * n, 4}), f.edges).item<double>();
  EXPECT_LT(l_rigid, 1e-5 * base);
}

// Its gradient (through eigvalsh) matches central differences, for J and p.
TEST(ArapRegRegularizer, GradientMatchesFiniteDifferences) {
  const Fixture f = make_fixture(2);
  torch::manual_seed(7);
  torch::Tensor J = torch::randn({f.p.size(0) * 3, 3}, torch::kDouble).requires_grad_(true);
  torch::Tensor p = f.p.clone().requires_grad_(true);
  arapreg_regularizer(p, J, f.edges).backward();
  const torch::Tensor grad_J = J.grad().clone(), grad_p = p.grad().clone();
  const auto loss = [&] {
    return arapreg_regularizer(p, J, f.edges).item<double>();
  };
  EXPECT_LT(largest_gradient_error(loss, J, grad_J, 11),
            1e-5 * (1 + grad_J.abs().max().item<double>()))
      << "dl/dJ";
  EXPECT_LT(largest_gradient_error(loss, p, grad_p, 11),
            1e-5 * (1 + grad_p.abs().max().item<double>()))
      << "dl/dp";
}

TEST(ArapLatentHessian, RejectsMismatchedShapes) {
  const Fixture f = make_fixture(2);
  EXPECT_THROW(arap_latent_hessian(f.p, torch::zeros({5, 2}, torch::kDouble), f.edges), c10::Error);
  EXPECT_THROW(arap_latent_hessian(f.p.narrow(1, 0, 2), torch::zeros({5, 2}), f.edges), c10::Error);
}

}  // namespace
}  // namespace arapd::learn
