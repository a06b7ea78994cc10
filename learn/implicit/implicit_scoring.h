#pragma once
// Stage III's score of an implicit generator (issue 19; paper section "Stage III: Latent
// Diffusion Optimization", "Implicit generative model"): a synthetic shape g(z) = 0 has no
// correspondence with the training shapes, so the closest training shape S_i (the mesh of its
// code z_i) is deformed onto it along GenCorres' path of 10 intermediate shapes, and
//     r_deform(z) = prctile_{p_c}( r_deform^j(S_i(z), S_i) ) + d_Haus(S_i(z), g(z)),
// where S_i(z) is the deformed S_i, r_deform^j the per-vertex rotation-fit residual of eq.
// Eq:Deformation:i (the mesh path's, on the kernel backend) and d_Haus the symmetric Hausdorff
// distance between the vertices of S_i(z) and of the mesh of g(z) (both meshed at the same
// resolution, so vertex sets stand for the surfaces at that resolution; the carried vertices lie
// on g = 0 while marching cubes' lie off it by their interpolation error, so a shape scored
// against itself scores a fraction of a grid cell, not 0). A synthetic shape that
// is not one closed genus-0 component gets w(z) = 0 (the paper's genus gate): its score is
// +infinity, which score_weights maps to 0.
//
// The path (GenCorres' deformation of the closest shape): codes z_t = z_i + (t / T)(z - z_i),
// t = 0..T; from the mesh of z_t, each vertex moves by the constraint solve's displacement for
// the direction z_{t+1} - z_t (geometry/kernels/level_set_displacement.h: the least-ARAP-energy
// motion onto the next level set to first order), then one Newton step along the gradient
// projects it onto g(., z_{t+1}) = 0, so first-order errors do not accumulate over the steps.

#include <string>
#include <vector>

#include <torch/torch.h>

#include "geometry/core/types.h"
#include "geometry/kernels/r_deform.h"
#include "gpu/backend.h"
#include "learn/implicit/implicit_decoder.h"
#include "learn/implicit/implicit_mesh.h"

namespace arapd::learn {

struct CarriedMesh {
  geometry::TriMesh mesh;  // source's connectivity, vertices on g(., to) = 0 (when ok)
  std::string problem;     // empty when ok; else why (a singular constraint solve)
  bool ok() const { return problem.empty(); }
};

// Carries `source`, a mesh of g(., from) = 0, onto g(., to) = 0 through `steps` >= 1 steps.
CarriedMesh carry_mesh(ImplicitDecoder& decoder, const geometry::TriMesh& source,
                       const torch::Tensor& from, const torch::Tensor& to, int steps = 10);

// The score of a synthetic surface `target` against the training mesh `source` and its carried
// copy `carried` (same connectivity as source), in data units: the p_c-th percentile of the
// per-vertex rotation-fit residuals of carried against source (options.p_c, options.mode) plus
// the Hausdorff distance between carried's and target's vertices.
double implicit_deformation_score(gpu::Backend& backend, const geometry::TriMesh& source,
                                  const geometry::TriMesh& carried, const geometry::TriMesh& target,
                                  const geometry::RDeformOptions& options);

// The score of code `target_code` with mesh `target` against the training code `source_code`
// with mesh `source`, genus gate included: +infinity when target is not one closed genus-0
// component (w = 0), or when the source is empty or the path's solve fails (`problem` then says
// why, else it is cleared); otherwise carry_mesh + implicit_deformation_score.
double gated_implicit_score(gpu::Backend& backend, ImplicitDecoder& decoder,
                            const ImplicitMesh& source, const torch::Tensor& source_code,
                            const ImplicitMesh& target, const torch::Tensor& target_code,
                            const geometry::RDeformOptions& options, int steps,
                            std::string* problem = nullptr);
// The same for several percentiles at once (one path, scored at each p_cs[k]; options.p_c
// unused): what arapd-eval's p_c sweep needs.
std::vector<double> gated_implicit_scores(
    gpu::Backend& backend, ImplicitDecoder& decoder, const ImplicitMesh& source,
    const torch::Tensor& source_code, const ImplicitMesh& target, const torch::Tensor& target_code,
    const geometry::RDeformOptions& options, const std::vector<double>& p_cs, int steps,
    std::string* problem = nullptr);

}  // namespace arapd::learn
