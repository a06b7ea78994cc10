#pragma once
// Evaluation of a trained run (paper section "Experimental Setup", Table 1; DESIGN.md section 5):
// what `arapd-eval` prints. No LibTorch in this header: programs include it.
//
// Metrics, all computed in the data's units (metres for the built-in families) and reported in
// the paper's units when the dataset's manifest says "m" (e_r, e_t in mm; d_W, d_n in cm):
//   e_r      mean per-vertex L2 distance between each TEST shape (split.json "test") and its
//            encode-decode reconstruction, averaged over the test shapes;
//   e_r opt  the same after latent optimization with the decoder frozen (ARAPReg's protocol,
//            TrainedModel::optimize_codes), starting from the encoder's codes;
//   d_W      exact Wasserstein distance (W1, uniform weights) between N generated shapes and the
//            training shapes, ground metric the symmetric Chamfer distance (mean
//            nearest-neighbour L2, geometry/kernels/chamfer_hausdorff.h), exact OT by network
//            simplex;
//   d_n      mean over generated shapes of the symmetric Hausdorff distance to the closest
//            training shape (closest by the Chamfer cost of d_W): memorization;
//   e_t      mean over the first K generated shapes of the symmetric Hausdorff distance between
//            the shape and the family's body model fitted to it from the closest training shape's
//            parameters (paper appendix "Parametric Fitting", geometry/body/fit_body_model.h);
//   corr     Pearson and Spearman correlation of r_deform(z) (closest training shape in latent
//            space, rigid fits, 80th percentile; paper section "Stage III") with e_t over the
//            same K shapes (paper Fig. 4).
// docs/evaluation.md explains each choice.

#include <cstdint>
#include <iosfwd>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "geometry/body/body_model.h"
#include "geometry/body/fit_body_model.h"
#include "geometry/core/shape_stack.h"
#include "geometry/core/types.h"
#include "geometry/kernels/chamfer_hausdorff.h"
#include "gpu/backend.h"

namespace arapd::learn {

// ---- metric math: small pure functions (tests call them without a model) ----

// Mean per-vertex L2 distance between corresponding shapes: (1 / sum n) sum_s sum_i
// ||a_s,i - b_s,i||, data units. a and b: the same number of shapes, each n by 3 with equal n.
// Throws geometry::InputError on mismatched sizes or an empty list.
double mean_vertex_error(const std::vector<geometry::MatrixX3d>& a,
                         const std::vector<geometry::MatrixX3d>& b);

// Shapes (each n by 3, equal n) as a float32 (S, n, 3) stack, the layout the kernels read.
geometry::ShapeStack to_shape_stack(const std::vector<geometry::MatrixX3d>& shapes);

// Row-wise argmin of a cost matrix (ties to the lower column): the closest column per row.
std::vector<geometry::Index> closest_columns(const geometry::RowMatrixXd& cost);

// Nearest reference row by Euclidean distance for each row of codes (codes: S by d, reference:
// T by d, T >= 1), as the one-entry lists gpu::r_deform takes. Closest in latent space.
std::vector<std::vector<geometry::Index>> closest_codes(const Eigen::MatrixXd& codes,
                                                        const Eigen::MatrixXd& reference);

struct WassersteinResult {
  double distance = 0;                   // d_W = sum_ij P_ij C_ij, data units
  geometry::RowMatrixXd cost;            // S_g by S_t Chamfer costs C_ij, data units
  std::vector<geometry::Index> closest;  // per generated shape, argmin_j C_ij
  int ot_rounds = 0;                     // network simplex solves (optimal_transport.h)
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

// 1-based ranks with ties sharing the average of the ranks they span (Spearman's convention).
std::vector<double> average_ranks(const std::vector<double>& x);
// Pearson's correlation coefficient; NaN when fewer than 2 values or a vector is constant.
// Throws InputError when the sizes differ.
double pearson(const std::vector<double>& x, const std::vector<double>& y);
// Spearman's rank correlation: Pearson of average_ranks (ties by average rank).
double spearman(const std::vector<double>& x, const std::vector<double>& y);

// ---- one run ----

struct EvaluateOptions {
  std::string run_dir;              // run folder written by arapd-train
  std::string data_dir;             // dataset; "" = the run's (run.json)
  std::string checkpoint;           // RUN/checkpoints/<name>.pt; "" = TrainedModel::load's default
  std::string gpu_backend = "cpu";  // cpu | vulkan | auto: kernels (gpu/backend.h) and networks
  std::int64_t samples = 2000;      // N generated shapes for d_W and d_n (the paper's 2000)
  std::int64_t et_samples = -1;     // K: e_t and corr on the first K samples; < 0 = min(N, 200)
  std::uint64_t seed = 0;           // sampler seed of the N codes
  int sampler_steps = 0;            // Heun steps; 0 = the run's config
  int optimize_iterations = 200;    // e_r opt: Adam steps per test shape (0: skip e_r opt)
  double optimize_lr = 0.05;        // e_r opt: Adam rate in units of the training codes' std
  // e_t: fit_body_model options. lambda: the regularizer's weight in squared data units per
  // squared parameter unit; the default 1e-4 (m^2 per rad^2) only keeps the fit from drifting
  // along directions the shape does not constrain, so a shape of the body model is fitted to
  // ~0. The paper's balanced rule (lambda < 0, fit term = lambda * regularizer at the solution)
  // stops half-way between the anchor and the target (docs/evaluation.md, measured there).
  geometry::BodyFitOptions fit = [] {
    geometry::BodyFitOptions f;
    f.lambda = 1e-4;
    return f;
  }();
  int threads = 0;                   // e_t: OpenMP threads over shapes; 0 = all
  std::ostream* progress = nullptr;  // progress lines (nullptr: none)
};

// One metric: its value in data units, or why it is not available.
struct Metric {
  bool available = false;
  double value = std::numeric_limits<double>::quiet_NaN();  // data units (corr: unitless)
  std::string reason;                                       // when not available
  std::int64_t count = 0;                                   // shapes it averages over
  double seconds = 0;                                       // wall time spent on it
};

struct Evaluation {
  std::string run_dir;
  std::string data_dir;
  std::string checkpoint;       // name of the checkpoint used ("stage1", "final", ...)
  std::string backend;          // kernel backend used and its device
  std::string units;            // the manifest's units
  bool paper_units = false;     // units == "m": e_r, e_t in mm and d_W, d_n in cm
  std::int64_t samples = 0;     // N
  std::int64_t et_samples = 0;  // K
  std::uint64_t seed = 0;
  std::int64_t train_shapes = 0, test_shapes = 0, vertices = 0;
  Metric e_r, e_r_opt, e_t, d_w, d_n, pearson, spearman;
  // e_t of the real test shapes (fitted the same way, from their closest training shape): the
  // floor of e_t for shapes the body model made, so e_t of generated shapes reads against it.
  Metric e_t_test;
  double optimize_lr = 0;             // the absolute Adam rate of e_r opt (latent units)
  double load_seconds = 0;            // loading the run and the data
  double sample_seconds = 0;          // sampling and decoding the N shapes
  double cost_matrix_seconds = 0;     // d_W's all-pairs Chamfer matrix (inside d_w.seconds)
  double ot_seconds = 0;              // d_W's exact OT (inside d_w.seconds)
  double seconds_per_fit = 0;         // e_t: mean wall time of one fit (threads included)
  double r_deform_seconds = 0;        // r_deform of the K shapes (inside pearson.seconds)
  double seconds = 0;                 // the whole evaluation
  std::vector<double> d_n_per_shape;  // N values, data units
  std::vector<double> e_t_per_shape;  // K values, data units
  std::vector<double> r_deform;       // K values, data units
  std::vector<int> fit_iterations;    // K values
};

// Evaluates one run. Throws geometry::InputError for an unknown run or checkpoint, a missing or
// points dataset, a dataset that does not match the run (vertex count, training indices), or
// bad options; std::runtime_error otherwise.
Evaluation evaluate(const EvaluateOptions& options);

// Factor from data units to the reported unit of a metric ("e_r", "e_t": 1000 when
// paper_units; "d_W", "d_n": 100) and that unit's name ("mm", "cm", or the data's units).
double report_scale(const Evaluation& evaluation, const std::string& metric);
std::string report_unit(const Evaluation& evaluation, const std::string& metric);

// The table of Table 1's layout: a header with units, then one row per evaluation.
std::string format_table(const std::vector<Evaluation>& evaluations);
// Every number of the evaluations as JSON text (values in reported and data units, counts,
// units, seconds, checkpoint, samples, seed, per-shape values).
std::string evaluation_json(const std::vector<Evaluation>& evaluations,
                            const EvaluateOptions& options);

}  // namespace arapd::learn
