#pragma once
// Conditional generation measured (paper section "Conditional Generation", Fig. 5 and the
// appendix's comparison by reconstruction error; `arapd-eval --conditional`,
// `arapd-complete --reconstruct-test`; docs/evaluation.md "Completion"). For each test shape
// (split.json "test") and each of its held-out partial views (learn/conditional/views.h, the
// test stream: never a training view), n completions are drawn from the run's conditional
// model and compared, in the data's units:
//   error            per completion, the mean vertex error ||V_i - V_i^gt|| against the test
//                    shape (mesh runs share the template, so vertices correspond);
//   mean-of-n        the mean of the n errors; best-of-n: their minimum (a multimodal completion
//                    is judged by its best sample, as the conditional-generation literature
//                    reports both);
//   diversity        the mean over pairs of completions of their mean vertex distance;
//   scan distance    per completion, the mean distance of the scan's points to its surface
//                    (exact point-to-triangle, geometry/mesh/closest_point.h): agreement with
//                    what was observed.
// and two references that say what the errors mean, per test shape:
//   unconditional    the same mean-of-n and best-of-n errors of n codes drawn from the run's
//                    own (unconditional) generator: what a scan adds;
//   reconstruction   the full shape through the run's encoder and decoder: the floor the
//                    decoder sets for any code.
// Each summary figure is the mean over the scans. No LibTorch in this header.

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "geometry/collection/shape_collection.h"
#include "geometry/core/types.h"
#include "learn/conditional/conditional_model.h"

namespace arapd::learn {

struct CompletionEvalOptions {
  int n = 8;                 // completions per scan (>= 1)
  std::int64_t shapes = 0;   // the first `shapes` test shapes (0: all)
  int views = 1;             // held-out views per test shape (>= 1)
  std::uint64_t seed = 0;    // sampler seed (scan k draws from seed + k)
  int sampler_steps = 0;     // 0: the run's diffusion.steps
  bool keep_shapes = false;  // keep the scans and completions (arapd-complete writes them)
};

// One scan's completions.
struct ScanCompletion {
  std::int64_t shape = -1;  // collection index of the test shape (-1: a user's scan)
  int view = 0;
  Eigen::Vector3d direction = Eigen::Vector3d::Zero();  // towards the viewpoint (test views)
  geometry::MatrixX3d scan;                             // kept with keep_shapes (or a user's)
  std::vector<geometry::MatrixX3d> completions;         // kept with keep_shapes
  std::vector<double> vertex_error;                     // n values (empty without ground truth)
  std::vector<double> scan_distance;                    // n values
  Eigen::MatrixXd scan_point_distance;                  // (scan points, n) with keep_shapes
  double diversity = 0.0;
  // evaluate_completions only: the references above for this test shape (data units).
  std::vector<double> unconditional_error;  // n values
  double reconstruction_error = 0.0;
};

// n completions of one scan, with the distances above; `truth` (the shape's vertices) gives the
// vertex errors, nullptr for a user's scan.
ScanCompletion complete_scan(ConditionalModel& model, const geometry::MatrixX3d& scan,
                             const geometry::MatrixX3d* truth, int n, std::uint64_t seed,
                             int sampler_steps, bool keep_shapes);

struct CompletionEval {
  std::string run_dir, checkpoint;
  std::string units;         // the manifest's
  bool paper_units = false;  // metres: reported in mm
  int n = 0;
  std::vector<ScanCompletion> scans;
  double mean_of_n = 0.0, best_of_n = 0.0, diversity = 0.0, scan_distance = 0.0;  // data units
  double unconditional_mean_of_n = 0.0, unconditional_best_of_n = 0.0, reconstruction = 0.0;
  double seconds = 0.0;
};

// The test shapes of `data` (the run's collection), their held-out views and completions.
CompletionEval evaluate_completions(ConditionalModel& model, const std::string& run_dir,
                                    const geometry::ShapeCollection& data,
                                    const CompletionEvalOptions& options);

// One row per evaluation (mm where the units are metres).
std::string format_completion_table(const std::vector<CompletionEval>& evaluations);
// Every figure, per run and per scan, as JSON text.
std::string completion_json(const std::vector<CompletionEval>& evaluations,
                            const CompletionEvalOptions& options);

}  // namespace arapd::learn
