// arapd-train: train a run (DESIGN.md section 6; paper sections "Stage I: Pretraining",
// "Stage II", "Stage III", "Conditional Generation").
// A thin layer over arapd::learn::train. Exit codes: 0 success, 2 bad input or usage (the
// message names the file, field or option), 1 any other failure (a non-finite loss names the
// step and the term). A killed run continues with --resume.
#include <iostream>
#include <string>

#include <CLI/CLI.hpp>

#include "apps/backend_option.h"
#include "apps/exit_codes.h"

#include "geometry/core/error.h"
#include "learn/common/progress.h"
#include "learn/conditional/train_conditional.h"
#include "learn/stages/train.h"

int main(int argc, char** argv) {
  namespace l = arapd::learn;
  CLI::App app{
      "arapd-train: learn a generative shape space from a dataset folder. Stage I: mesh "
      "autoencoder, then latent diffusion on the training codes; --stage all adds the "
      "ARAPDiffusion rounds: Stage II (decoder fine-tuning with the normalized ARAP regularizer "
      "on codes sampled from the diffusion model) and Stage III (diffusion fine-tuning on the "
      "training codes plus synthetic codes weighted by their deformation score)."};
  app.footer(
      "The run folder gets config.toml (a copy of --config), run.json, log.jsonl (one JSON "
      "object per epoch and per round) and checkpoints/ (last.pt, stage1.pt, round_NN.pt, "
      "final.pt). Shipped configs: configs/tiny.toml (seconds), configs/demo.toml (minutes on 2 "
      "cores), configs/paper.toml (paper scale, a GPU). The ablations and the ARAPReg baseline of "
      "the paper's Table 1 are --variant NoReg | NoDeReg | NoLaReg | AlterDiff | ARAPReg: the "
      "config's changes that make each (with the epochs of the skipped rounds given to Stage "
      "I, so every variant trains as long); docs/training.md lists them.\nExit codes: 0 success, 2 "
      "bad input or usage, 1 other failures.");
  l::TrainOptions options;
  std::string stage;
  bool plain = false;
  app.add_option("--config", options.config_path,
                 "TOML config (every field documented in configs/*.toml); with --resume the "
                 "run's own config.toml is used and --config, if given, must equal it");
  app.add_option("--data", options.data_dir,
                 "dataset folder of kind mesh (arapd-data make/import); with --resume the run's "
                 "recorded folder is the default");
  std::string run_dir;
  app.add_option("--out", options.run_dir, "run folder (new, or empty; with --resume: existing)");
  app.add_option("--run", run_dir,
                 "with --stage conditional: the trained run whose decoder the conditional model "
                 "uses (its model goes to RUN/conditional)");
  app.add_option("--stage", stage,
                 "I: Stage I only (the default for a new run); all: Stage I then the rounds of "
                 "stages II/III (a finished Stage I run resumed with --stage all goes on); "
                 "conditional: a conditional model for completing partial scans, on a trained "
                 "run's fixed decoder (--run RUN; [conditional] of its config, --set "
                 "conditional.field=value)")
      ->check(CLI::IsMember({"I", "all", "conditional"}));
  app.add_option("--set", options.overrides,
                 "section.field=value over the config (repeatable), e.g. stages.rounds=2; the "
                 "run's config.toml records the result");
  app.add_option("--variant", options.variant,
                 "ARAPDiffusion (default) | NoReg | NoDeReg | NoLaReg | AlterDiff | ARAPReg: a "
                 "Table 1 variant of the config, with equal epochs (docs/training.md)");
  app.add_flag("--resume", options.resume, "continue the run from checkpoints/last.pt");
  arapd::apps::add_backend_option(
      app, options.gpu_backend,
      "cpu | vulkan | cuda | auto: where networks and geometry kernels run");
  app.add_flag("--plain", plain, "plain progress lines even on a terminal");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }
  options.terminal = !plain && l::stdout_is_terminal();
  if (stage == "conditional") {
    return arapd::apps::run_with_exit_codes("arapd-train: ", [&] {
      if (run_dir.empty())
        throw arapd::geometry::InputError(
            "--stage conditional needs --run RUN (a trained run; the model goes to "
            "RUN/conditional)");
      if (!options.config_path.empty() || !options.data_dir.empty() || !options.variant.empty() ||
          !options.run_dir.empty())
        throw arapd::geometry::InputError(
            "--stage conditional takes --run, --set conditional.*, --resume and --gpu-backend; "
            "--config, --data, --out and --variant belong to the run's own training");
      l::ConditionalTrainOptions c;
      c.run_dir = run_dir;
      c.overrides = options.overrides;
      c.resume = options.resume;
      c.gpu_backend = options.gpu_backend;
      c.terminal = options.terminal;
      l::train_conditional(c);
      return 0;
    });
  }
  if (!run_dir.empty()) {
    std::cerr << "arapd-train: --run is for --stage conditional; a run's own training takes "
                 "--out\n";
    return 2;
  }
  if (options.run_dir.empty()) {
    std::cerr << "arapd-train: --out is required\n";
    return 2;
  }
  options.stage = stage == "all" ? l::Stage::kAll
                  : stage == "I" ? l::Stage::kI
                                 : l::Stage::kDefault;
  return arapd::apps::run_with_exit_codes("arapd-train: ", [&] {
    l::train(options);
    return 0;
  });
}
