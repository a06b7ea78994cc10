#pragma once
// The normalized ARAP regularizer of Stage II (paper section "Stage II: Shape Decoder
// Optimization" and appendix "Normalized ARAP Reg"; DESIGN.md section 2):
//     H = J^T Hbar(p) J,   E = J^T J + delta I,   l_reg = trace(E^-1 H),
// where p = m(z) (n by 3) is a decoded mesh, J = dm/dz (3n by d) and Hbar(p) the ARAP Hessian of
// geometry/kernels/arap_hessian.h (same convention: d^T Hbar d = e(p, d), so Hbar = 2 (L (x) I3) -
// B C^+ B^T). Since H_n = E^-1/2 H E^-1/2 is symmetric positive semi-definite, trace(E^-1 H) is
// its nuclear norm. Rigid motions of the decoded shape cost nothing; the normalization by E
// makes l_reg invariant to a rescaling (or any invertible linear map) of the latent space.
//
// Hbar is applied by gathers and scatters over the 1-ring edges inside autograd, never formed:
// for each directed edge (i, j) with e_ij = p_i - p_j and each column k of J,
//     delta_ij(k) = J_i(k) - J_j(k),   b_i(k) = sum_j e_ij x delta_ij(k),
//     H_kl = sum_(i,j) delta_ij(k) . delta_ij(l) - sum_i b_i(k)^T C_i^+ b_i(l),
// with C_i = sum_j (|e_ij|^2 I - e_ij e_ij^T). Gradients reach J and p (through e_ij and C_i^+).
// The d x d algebra (H, E, the solve) runs in double precision.

#include <functional>
#include <utility>

#include <torch/torch.h>

#include "geometry/mesh/adjacency.h"

namespace arapd::learn {

// The directed 1-ring edges of adj as a (2, E) int64 tensor (row 0: i, row 1: j in N(i)); each
// undirected edge appears twice, as in Hbar's sums over N(i).
torch::Tensor directed_edges(const geometry::Adjacency& adj, const torch::Device& device);

// H = J^T Hbar(p) J. p: (n, 3); J: (3n, d), vertex-major rows (row 3 i + c is coordinate c of
// vertex i); edges from directed_edges. Returns (d, d) double, symmetric.
torch::Tensor arap_latent_hessian(const torch::Tensor& p, const torch::Tensor& J,
                                  const torch::Tensor& edges);

// l_reg = trace((J^T J + delta I)^-1 J^T Hbar(p) J), a 0-d double tensor. delta > 0 keeps E
// invertible when J is rank-deficient (paper appendix: a small constant).
torch::Tensor normalized_arap_regularizer(const torch::Tensor& p, const torch::Tensor& J,
                                          const torch::Tensor& edges, double delta = 1e-6);

// ARAPReg's l_reg (Huang et al. 2021; paper eq. Eq:ARAPReg:Training:Loss and appendix
// "Details of ARAPReg"): a norm of the pull-back metric H = J^T Hbar(p) J without the
// normalization by J^T J, sum_i sqrt(max(lambda_i(H), 0)) over the eigenvalues of H (the
// Schatten-1/2 choice of ARAPReg's robust norm). It grows linearly with the scale of J, so it
// also shrinks the decoder's latent Jacobian, which the normalized form does not. Eigenvalues
// below 1e-12 of the largest are clamped there before the square root (its derivative at 0 is
// unbounded). A 0-d double tensor; gradients reach J and p.
torch::Tensor arapreg_regularizer(const torch::Tensor& p, const torch::Tensor& J,
                                  const torch::Tensor& edges);

// m(z) and J = dm/dz at one code z (d) by forward finite differences along the columns of
// `directions` (d by k: the identity for all d directions, or k random unit vectors as ARAPReg
// does), with step h in latent units (the caller scales it to the latent spread):
// J(:, k) = (m(z + h u_k) - m(z)) / h. One batched decode of k + 1 codes; the graph runs
// through `decode` ((B, d) -> (B, n, 3)), so l_reg's gradient reaches the decoder through J and
// through p = m(z). Returns {p (n, 3), J (3n, k)}.
std::pair<torch::Tensor, torch::Tensor> decoder_jacobian(
    const std::function<torch::Tensor(const torch::Tensor&)>& decode, const torch::Tensor& z,
    const torch::Tensor& directions, double h);

}  // namespace arapd::learn
