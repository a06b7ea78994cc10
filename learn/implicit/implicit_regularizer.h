#pragma once
// Stage II's regularizer for implicit decoders (issue 19; paper sections "GenCorres" and
// "Stage II: Shape Decoder Optimization", appendix "Details of GenCorres"): GenCorres' local
// parameterization turns the implicit generator into a mesh generator around a code z, and
// the normalized ARAP regularizer of the mesh path (learn/mesh/arap_regularizer.h) is taken of
// it:
//     m        a mesh of {g(., z) = 0} (learn/implicit/implicit_mesh.h), held fixed;
//     a_i, b_i = dg/dx (m_i, z), dg/dz (m_i, z);
//     d(z, v)  = argmin d^T Hbar(m) d  s.t.  a_i . d_i + b_i . v = 0   (eq. Eq:Implicit:Constraint,
//                geometry/kernels/level_set_displacement.h);
//     J        = [d(z, v_1) ... d(z, v_k)]  (the columns of `directions`: all d or k random);
//     l_reg    = trace((J^T J + delta I)^-1 J^T Hbar(m) J).
//
// Gradients reach the decoder's weights through a and b (they depend on them) by implicit
// differentiation of the KKT system K [d; lambda] = [0; f]: with [w; mu] the adjoint solve
// K [w; mu] = [dl/dd; 0],
//     dl/da_i = -sum_k (lambda_ik w_ik + mu_ik d_ik),   dl/db_i = -sum_k mu_ik v_k,
// and those are pulled back to the weights by a double backward through the decoder. The mesh
// m is held fixed (its vertices move with the weights only through the marching-cubes root
// finding, which GenCorres' parameterization does not differentiate either): l_reg is a
// function of the weights at fixed m, and its gradient is exact for that function (tested
// against finite differences).

#include <string>

#include <torch/torch.h>
#include <Eigen/Core>

#include "geometry/core/types.h"
#include "learn/implicit/implicit_decoder.h"

namespace arapd::learn {

// g(x_i, z) and its derivatives at points x (n, 3) for one code z (d), in the decoder's dtype
// and on its device. With create_graph the derivatives keep their graph to the weights.
struct SurfaceDerivatives {
  torch::Tensor value;  // (n)
  torch::Tensor dx;     // (n, 3): dg/dx
  torch::Tensor dz;     // (n, d): dg/dz
};
SurfaceDerivatives surface_derivatives(ImplicitDecoder& decoder, const torch::Tensor& x,
                                       const torch::Tensor& z, bool create_graph);

// Which norm of the pull-back metric J^T Hbar J: the paper's normalized l_reg, or ARAPReg's
// sum of square roots of its eigenvalues (the form GenCorres trains with, as the mesh path's
// arapreg_regularizer; not invariant to a rescaling of the latent space).
enum class ImplicitRegularizerForm { kNormalized, kArapReg };

struct ImplicitRegularizer {
  bool ok = false;
  std::string problem;       // when !ok: why the code was skipped (a singular KKT system)
  double value = 0.0;        // l_reg
  Eigen::MatrixXd jacobian;  // 3n x k: the displacements d(z, v_k), vertex-major rows
};

// l_reg at the mesh `mesh` of code z (d) along the columns of `directions` (d x k), with
// delta = delta_relative times the mean squared column norm of J (as the mesh path's
// regularizer.delta; its dependence on J is differentiated too; unused by kArapReg). With
// backward_weight != 0, backward_weight * dl_reg / dweights is added to the decoder's gradients. A
// degenerate surface (empty mesh, a vanishing gradient, a failed factorization) returns ok = false
// and touches no gradient.
ImplicitRegularizer implicit_regularizer(
    ImplicitDecoder& decoder, const geometry::TriMesh& mesh, const torch::Tensor& z,
    const torch::Tensor& directions, double delta_relative, double backward_weight = 0.0,
    ImplicitRegularizerForm form = ImplicitRegularizerForm::kNormalized);

}  // namespace arapd::learn
