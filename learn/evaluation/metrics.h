#pragma once
// The metric math of arapd-eval (paper section "Experimental Setup", Table 1; DESIGN.md section
// 5; learn/evaluation/evaluate.h says what each metric is): small functions over shapes that
// tests call without a model. No LibTorch in this header.

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "geometry/body/body_model.h"
#include "geometry/body/fit_body_model.h"
#include "geometry/core/shape_stack.h"
#include "geometry/core/types.h"
#include "geometry/kernels/chamfer_hausdorff.h"
#include "gpu/backend.h"

namespace arapd::learn {

// Mean per-vertex L2 distance between corresponding shapes: (1 / sum n) sum_s sum_i
// ||a_s,i - b_s,i||, data units. a and b: the same number of shapes, each n by 3 with equal n.
// Throws geometry::InputError on mismatched sizes or an empty list.
double mean_vertex_error(const std::vector<geometry::MatrixX3d>& a,
                         const std::vector<geometry::MatrixX3d>& b);

// The largest per-vertex L2 distance over all corresponding shapes and vertices (hands and
// feet, where the mean hides them), data units; the same checks as mean_vertex_error.
double max_vertex_error(const std::vector<geometry::MatrixX3d>& a,
                        const std::vector<geometry::MatrixX3d>& b);

// Shapes (each n by 3, equal n) as a float32 (S, n, 3) stack, the layout the kernels read.
geometry::ShapeStack to_shape_stack(const std::vector<geometry::MatrixX3d>& shapes);

// Row-wise argmin of a cost matrix (ties to the lower column): the closest column per row.
std::vector<geometry::Index> closest_columns(const geometry::RowMatrixXd& cost);

struct WassersteinResult {
  double distance = 0;                   // d_W = sum_ij P_ij C_ij, data units
  geometry::RowMatrixXd cost;            // S_g by S_t Chamfer costs C_ij, data units
  std::vector<geometry::Index> closest;  // per generated shape, argmin_j C_ij
  int ot_rounds = 0;                     // subproblem solves (optimal_transport.h)
  double cost_seconds = 0;               // wall time of the all-pairs Chamfer matrix
  double ot_seconds = 0;                 // wall time of the exact OT
};

// d_W of the paper: exact optimal transport between the uniform distributions on the
// generated shapes (S_g >= 1, n points each) and the training shapes (S_t >= 1, same n or not),
// ground metric = symmetric Chamfer distance, the cost matrix from backend's all-pairs kernel.
// Sizes may differ (then the plan splits mass). Throws InputError on empty stacks.
WassersteinResult wasserstein_distance(gpu::Backend& backend,
                                       const geometry::ShapeStackView& generated,
                                       const geometry::ShapeStackView& training);
// The same from a ready cost matrix (n by m, finite): sum_ij P_ij C_ij of the optimal plan.
double wasserstein_distance(const geometry::RowMatrixXd& cost);

// d_n per generated shape: symmetric Hausdorff distance between generated shape s and training
// shape closest[s] (S_g entries, indices into training), data units, by the backend.
std::vector<double> nearest_shape_hausdorff(gpu::Backend& backend,
                                            const geometry::ShapeStackView& generated,
                                            const geometry::ShapeStackView& training,
                                            const std::vector<geometry::Index>& closest);

// e_t per shape: fits `model` to shapes[s] from init[s] (params.npy layout, the closest
// training shape's parameters; also the regularizer's anchor) with geometry::fit_body_model,
// then the symmetric Hausdorff distance (by the backend) between shapes[s] and the fit's
// vertices, data units. With at least `threads` shapes (0: omp_get_max_threads()) the shapes
// are fitted in parallel, one per thread, and each fit's own OpenMP Jacobian loop runs as a
// nested, inactive region; with fewer, one after another on all threads. fits, when given,
// receives every fit.
std::vector<double> template_fit_errors(gpu::Backend& backend, const geometry::BodyModel& model,
                                        const std::vector<geometry::MatrixX3d>& shapes,
                                        const std::vector<Eigen::VectorXd>& init,
                                        const geometry::BodyFitOptions& options = {},
                                        int threads = 0,
                                        std::vector<geometry::BodyFit>* fits = nullptr);

}  // namespace arapd::learn
