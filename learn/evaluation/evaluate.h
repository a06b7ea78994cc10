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
//   d_W      exact Wasserstein distance (W1, uniform weights) between N generated shapes and R
//            fresh shapes drawn from the dataset's family generator (paper Sec. 4: the
//            distance to the training *distribution*, resampled for evaluation; built-in
//            families only), ground metric the symmetric Chamfer distance (mean
//            nearest-neighbour L2, geometry/kernels/chamfer_hausdorff.h), exact OT by network
//            simplex;
//   d_W train  the same against the training shapes (every collection; rewards memorizing
//            them, so it is the fallback for imports, not the paper's d_W);
//   d_n      mean over generated shapes of the symmetric Hausdorff distance to the closest
//            training shape (closest by the Chamfer cost of d_W): memorization;
//   e_t      mean over the first K generated shapes of the symmetric Hausdorff distance between
//            the shape and the family's body model fitted to it from the closest training shape's
//            parameters (paper appendix "Parametric Fitting", geometry/body/fit_body_model.h);
//   corr     Pearson and Spearman correlation of r_deform(z) (the run's scoring.p_c, fit and
//            top_k, as Stage III scores: closest training shapes in latent space, by default
//            rigid fits and the 80th percentile; paper section "Stage III") with e_t over the
//            same K shapes (paper Fig. 4).
// docs/evaluation.md explains each choice. The metric math is learn/evaluation/metrics.h and
// correlation.h; the table and JSON, learn/evaluation/report.h.

#include <cstdint>
#include <iosfwd>
#include <limits>
#include <string>
#include <vector>

#include "geometry/body/fit_body_model.h"
#include "gpu/backend.h"

namespace arapd::learn {

struct EvaluateOptions {
  std::string run_dir;     // run folder written by arapd-train
  std::string data_dir;    // dataset; "" = the run's (run.json)
  std::string checkpoint;  // RUN/checkpoints/<name>.pt; "" = TrainedModel::load's default
  // Where kernels (gpu/backend.h) and networks run (learn/common/placement.h decides).
  gpu::BackendKind gpu_backend = gpu::BackendKind::kCpu;
  std::int64_t samples = 2000;   // N generated shapes for d_W and d_n (the paper's 2000)
  std::int64_t et_samples = -1;  // K: e_t and corr on the first K samples; < 0 = min(N, 200)
  std::uint64_t seed = 0;        // sampler seed of the N codes
  // R: d_W's reference set, this many shapes drawn from the dataset's family generator
  // (geometry::family_options; the paper's 2000); 0 = none (d_W n/a, d_W train only).
  std::int64_t reference_shapes = 2000;
  // Seed of the reference draw; 0 = the dataset's seed + 1 (another draw of the same family).
  std::uint64_t reference_seed = 0;
  int sampler_steps = 0;  // Heun steps; 0 = the run's config
  // Implicit runs: meshing halvings of the coarse step (TrainedModel::set_grid_levels); < 0 =
  // the run's implicit.grid_levels.
  int grid_levels = -1;
  int optimize_iterations = 200;  // e_r opt: Adam steps per test shape (0: skip e_r opt)
  double optimize_lr = 0.05;      // e_r opt: Adam rate in units of the training codes' std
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
  // OpenMP threads of e_t's fits (over shapes) and of the d_W / d_n kernels; 0 = all cores.
  // (Loading the run sets LibTorch's threads to its run.threads, which OpenMP shares; the
  // kernels would otherwise run on one thread: the 2000 x 1980 Chamfer matrix, 361 s.)
  int threads = 0;
  // Paper Fig. 4(b): corr again with r_deform's percentile p_c set to each of these (in
  // (0, 100)), on the same K samples and e_t fits. Empty: only the run's own p_c.
  std::vector<double> pc_sweep;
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
  std::string checkpoint;  // name of the checkpoint used ("stage1", "final", ...)
  // Which file that was and where it stands in training (issue 16: every evaluation says what
  // it measured): its path, size and modification time (UTC), and the state it holds.
  struct Provenance {
    std::string path;
    std::uintmax_t bytes = 0;
    std::string modified_utc;  // "YYYY-MM-DDTHH:MM:SSZ"
    std::string phase;         // "done" (Stage I), "finished" (every round), ...
    int round = 0, epoch = 0;
    std::int64_t step = 0;
  } provenance;
  std::string backend;          // kernel backend used and its device
  std::string units;            // the manifest's units
  bool paper_units = false;     // units == "m": e_r, e_t in mm and d_W, d_n in cm
  std::int64_t samples = 0;     // N
  std::int64_t et_samples = 0;  // K
  std::uint64_t seed = 0;
  // vertices: of the template; for an implicit run, points per cloud of its data.
  std::int64_t train_shapes = 0, test_shapes = 0, vertices = 0;
  // An implicit run (learn/evaluate.cpp "The implicit path"): its sampled surfaces' topology
  // and cost, and the test clouds whose reconstruction was empty (left out of e_r).
  bool implicit = false;
  std::int64_t genus0_surfaces = 0, empty_surfaces = 0, empty_reconstructions = 0;
  std::int64_t genus0_reconstructions = 0;
  // Components meshing removed (implicit.min_component_fraction of the run's config) from the
  // sampled surfaces and the test reconstructions; the counts above are after the removal.
  double min_component_fraction = 0.0;
  int grid_levels = 0;   // meshing halvings used (the grid: (coarse - 1) * 2^levels + 1)
  int grid_samples = 0;  // that grid's samples per axis
  std::int64_t dropped_sample_components = 0, dropped_test_components = 0;
  std::int64_t decoder_evaluations = 0;
  Metric e_r, e_r_opt, e_t, d_w, d_n, pearson, spearman;
  Metric d_w_train;                   // d_W against the training shapes
  std::int64_t reference_shapes = 0;  // R drawn for d_W (0 when d_W is n/a)
  std::uint64_t reference_seed = 0;   // their seed
  double reference_seconds = 0;       // drawing them (inside d_w.seconds)
  // e_t of the real test shapes (fitted the same way, from their closest training shape): the
  // floor of e_t for shapes the body model made, so e_t of generated shapes reads against it.
  Metric e_t_test;
  // The largest vertex error of e_r's reconstructions (one vertex of one test shape).
  Metric e_r_max;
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
  std::vector<double> r_deform;       // K values, data units (implicit: NaN where gated)
  std::int64_t r_deform_gated = 0;    // implicit: fitted surfaces the genus gate left unscored
  struct PcCorrelation {
    double p_c = 0, pearson = 0, spearman = 0;  // NaN where r_deform or e_t is constant
  };
  std::vector<PcCorrelation> pc_sweep;  // one per EvaluateOptions::pc_sweep (needs corr)
  std::vector<int> fit_iterations;      // K values
};

// Evaluates one run (a mesh run on its mesh dataset, an implicit run on its points dataset:
// e_r, d_W, d_W train and d_n as the header says, with shapes as point samples of the meshed
// surfaces, evaluate.cpp "The implicit path"). Throws geometry::InputError for an unknown run or
// checkpoint, a missing dataset or one of the other kind, a dataset that does not match the run
// (vertex count, training indices), or bad options; std::runtime_error otherwise.
Evaluation evaluate(const EvaluateOptions& options);

}  // namespace arapd::learn
