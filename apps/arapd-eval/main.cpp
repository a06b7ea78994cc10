// arapd-eval: the metrics of the paper's Table 1 for a trained run (DESIGN.md sections 5-6):
// e_r (with and without latent optimization), e_t, d_W, d_n, and the correlation of r_deform
// with e_t. A thin layer over arapd::learn::evaluate (learn/evaluation/evaluate.h;
// docs/evaluation.md). The table goes to stdout, progress lines to stderr, --json is written to a
// temporary name and renamed. Exit codes: 0 success, 2 bad input or usage, 1 other failures.
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "apps/backend_option.h"
#include "apps/exit_codes.h"
#include "apps/number_checks.h"

#include "geometry/collection/shape_collection.h"
#include "geometry/core/error.h"
#include "geometry/core/file_util.h"
#include "learn/conditional/conditional_model.h"
#include "learn/evaluation/completion_eval.h"
#include "learn/evaluation/evaluate.h"
#include "learn/evaluation/report.h"
#include "learn/stages/model.h"

namespace {
namespace fs = std::filesystem;
using arapd::geometry::InputError;

struct Args {
  arapd::learn::EvaluateOptions options;
  bool conditional = false;
  arapd::learn::CompletionEvalOptions completion;
  std::vector<std::string> compare;
  std::string json;
};

// Everything the evaluation needs that can be checked cheaply, before minutes of work: every
// run folder and its checkpoint, the --data folder, and that the --json target can be written.
void check_before_work(const Args& args) {
  arapd::learn::TrainedModel::check_run(args.options.run_dir, args.options.checkpoint);
  for (const std::string& other : args.compare)
    arapd::learn::TrainedModel::check_run(other, args.options.checkpoint);
  if (args.conditional) {
    arapd::learn::ConditionalModel::check_run(args.options.run_dir);
    for (const std::string& other : args.compare) arapd::learn::ConditionalModel::check_run(other);
  }
  const std::string& data = args.options.data_dir;
  if (!data.empty() && !fs::is_regular_file(fs::path(data) / "manifest.json"))
    throw InputError("--data '" + data + "': not a dataset folder (no manifest.json)");
  if (!args.json.empty()) {
    const fs::path target(args.json);
    if (fs::is_directory(target)) throw InputError("--json '" + args.json + "' is a folder");
    const fs::path folder = target.has_parent_path() ? target.parent_path() : fs::path(".");
    if (!fs::is_directory(folder))
      throw InputError("--json '" + args.json + "': the folder '" + folder.string() +
                       "' does not exist");
    if (::access(folder.c_str(), W_OK) != 0)
      throw InputError("--json '" + args.json + "': cannot write in '" + folder.string() +
                       "': " + std::strerror(errno));
  }
}

// --conditional: completions of the test shapes' held-out partial views, one row per run.
int run_conditional(Args& args) {
  std::vector<arapd::learn::CompletionEval> evaluations;
  args.completion.seed = args.options.seed;
  args.completion.sampler_steps = args.options.sampler_steps;
  std::vector<std::string> runs = {args.options.run_dir};
  runs.insert(runs.end(), args.compare.begin(), args.compare.end());
  for (const std::string& run_dir : runs) {
    arapd::learn::ConditionalModel model =
        arapd::learn::ConditionalModel::load(run_dir, args.options.gpu_backend);
    const std::string data_dir =
        !args.options.data_dir.empty() ? args.options.data_dir : model.base().data_dir();
    std::cerr << "completing test views of " << data_dir << " with " << model.checkpoint_path()
              << "\n";
    evaluations.push_back(arapd::learn::evaluate_completions(
        model, run_dir, arapd::geometry::read_shape_collection(data_dir), args.completion));
  }
  std::cout << arapd::learn::format_completion_table(evaluations);
  if (!args.json.empty()) {
    arapd::geometry::write_file_atomically(
        args.json, arapd::learn::completion_json(evaluations, args.completion));
    std::cout << "wrote " << args.json << "\n";
  }
  return 0;
}

int run(Args& args) {
  check_before_work(args);
  if (args.conditional) return run_conditional(args);
  args.options.progress = &std::cerr;
  std::vector<arapd::learn::Evaluation> evaluations;
  evaluations.push_back(arapd::learn::evaluate(args.options));
  for (const std::string& other : args.compare) {
    arapd::learn::EvaluateOptions options = args.options;
    options.run_dir = other;
    evaluations.push_back(arapd::learn::evaluate(options));
  }
  std::cout << arapd::learn::format_table(evaluations);
  if (!args.json.empty()) {
    const std::string text = arapd::learn::evaluation_json(evaluations, args.options);
    arapd::geometry::write_file_atomically(args.json, text);
    std::cout << "wrote " << args.json << "\n";
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"arapd-eval: the paper's Table 1 metrics for a trained run (docs/evaluation.md)."};
  app.footer(
      "Metrics (mm / cm when the dataset's units are metres, else the data's units):\n"
      "  e_r      mean per-vertex L2 error of the test shapes (split.json \"test\") through the "
      "encoder and decoder\n"
      "  e_r opt  the same after optimizing each test code with the decoder frozen (ARAPReg's "
      "protocol)\n"
      "  e_t      Hausdorff distance of a generated shape to its body-model fit, started from the "
      "closest training shape's parameters (mean over --et-samples; n/a without a body model)\n"
      "  d_W      exact Wasserstein distance between --samples generated shapes and --reference "
      "fresh shapes drawn from the dataset's family generator (the paper's protocol; built-in "
      "families only), Chamfer ground metric\n"
      "  d_W train  the same against the training shapes (any dataset; rewards memorization)\n"
      "  d_n      Hausdorff distance of a generated shape to its closest training shape (mean; "
      "memorization)\n"
      "  corr     Pearson/Spearman correlation of r_deform with e_t over the e_t samples (paper "
      "Fig. 4)\n"
      "Exit codes: 0 success, 2 bad input or usage, 1 other failures.");
  Args args;
  auto& o = args.options;
  app.add_option("--run", o.run_dir, "run folder written by arapd-train")->required();
  app.add_option("--data", o.data_dir, "dataset folder (default: the run's, from run.json)");
  app.add_option("--samples", o.samples, "N generated shapes for d_W and d_n")
      ->check(arapd::apps::kPositive)
      ->capture_default_str();
  app.add_option("--et-samples", o.et_samples,
                 "K: e_t and corr on the first K samples (default min(N, 200): fits are "
                 "CPU-heavy)")
      ->check(arapd::apps::kNonNegative);
  app.add_option("--seed", o.seed, "sampler seed")->capture_default_str();
  app.add_option("--reference", o.reference_shapes,
                 "R shapes drawn from the dataset's family generator for d_W (0: none; d_W "
                 "train only)")
      ->check(arapd::apps::kNonNegative)
      ->capture_default_str();
  app.add_option("--reference-seed", o.reference_seed,
                 "seed of the reference draw (0: the dataset's seed + 1)")
      ->capture_default_str();
  app.add_option("--checkpoint", o.checkpoint,
                 "checkpoint name in RUN/checkpoints without .pt (default: final, else stage1)");
  app.add_option("--sampler-steps", o.sampler_steps,
                 "Heun steps of the EDM sampler (0: the run's config)")
      ->check(arapd::apps::kNonNegative)
      ->capture_default_str();
  app.add_option("--grid-levels", o.grid_levels,
                 "implicit runs: meshing halvings of the coarse step (grid (coarse - 1) * 2^L + 1 "
                 "per axis; default: the run's implicit.grid_levels, e.g. 3: 129^3)")
      ->check(CLI::Range(0, 8));
  app.add_option("--pc-sweep", o.pc_sweep,
                 "corr again at each of these r_deform percentiles p_c, e.g. "
                 "50,60,70,80,90,95 (paper Fig. 4b; same samples and fits)")
      ->delimiter(',');
  app.add_option("--opt-iterations", o.optimize_iterations,
                 "e_r opt: Adam steps per test code (0: skip)")
      ->check(arapd::apps::kNonNegative)
      ->capture_default_str();
  app.add_option("--opt-lr", o.optimize_lr,
                 "e_r opt: Adam rate in units of the training codes' standard deviation")
      ->check(arapd::apps::kPositive)
      ->capture_default_str();
  std::string et_lambda = "1e-4";
  app.add_option("--et-lambda", et_lambda,
                 "e_t: regularizer weight of the body-model fit (squared data units per squared "
                 "parameter unit), or \"balanced\" for the paper's rule (fit term = lambda * "
                 "regularizer at the solution; stops half-way, docs/evaluation.md)")
      ->capture_default_str();
  app.add_option("--threads", o.threads, "e_t: threads fitting shapes in parallel (0: all)")
      ->check(arapd::apps::kNonNegative)
      ->capture_default_str();
  arapd::apps::add_backend_option(app, o.gpu_backend,
                                  "cpu | vulkan | cuda | auto (kernels and networks)");
  app.add_option("--compare", args.compare, "other runs evaluated the same way, one row each");
  app.add_option("--json", args.json, "write every number as JSON to this file");
  app.add_flag("--conditional", args.conditional,
               "completion errors of the run's conditional model on held-out partial views of "
               "the test shapes instead of Table 1 (mean-of-n and best-of-n vertex error, "
               "diversity, scan-to-completion distance; docs/evaluation.md \"Completion\")");
  app.add_option("--n", args.completion.n, "--conditional: completions per view")
      ->check(arapd::apps::kPositive)
      ->capture_default_str();
  app.add_option("--shapes", args.completion.shapes,
                 "--conditional: the first K test shapes (0: all)")
      ->check(arapd::apps::kNonNegative)
      ->capture_default_str();
  app.add_option("--views", args.completion.views, "--conditional: held-out views per test shape")
      ->check(arapd::apps::kPositive)
      ->capture_default_str();
  try {
    app.parse(argc, argv);
    if (et_lambda == "balanced") {
      o.fit.lambda = -1.0;
    } else {
      std::size_t used = 0;
      double value = -1.0;
      try {
        value = std::stod(et_lambda, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used != et_lambda.size() || !(value >= 0.0))
        throw CLI::ValidationError(
            "--et-lambda", "expected a number >= 0 or \"balanced\", got '" + et_lambda + "'");
      o.fit.lambda = value;
    }
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }
  return arapd::apps::run_with_exit_codes("arapd-eval: ", [&] { return run(args); });
}
