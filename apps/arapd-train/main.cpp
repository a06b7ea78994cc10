// arapd-train: train a run (DESIGN.md section 6; paper section "Stage I: Pretraining").
// A thin layer over arapd::learn::train. Exit codes: 0 success, 2 bad input or usage (the
// message names the file, field or option), 1 any other failure (a non-finite loss names the
// step and the term). A killed run continues with --resume.
#include <iostream>
#include <string>

#include <CLI/CLI.hpp>

#include "geometry/error.h"
#include "learn/progress.h"
#include "learn/train.h"

int main(int argc, char** argv) {
  namespace l = arapd::learn;
  CLI::App app{
      "arapd-train: learn a generative shape space from a dataset folder (Stage I: mesh "
      "autoencoder, then EDM latent diffusion on the training codes)."};
  app.footer(
      "The run folder gets config.toml (a copy of --config), run.json, log.jsonl (one JSON "
      "object per epoch) and checkpoints/ (last.pt, stage1.pt). Shipped configs: "
      "configs/tiny.toml (seconds), configs/demo.toml (minutes on 2 cores), configs/paper.toml "
      "(paper scale, a GPU).\nExit codes: 0 success, 2 bad input or usage, 1 other failures.");
  l::TrainOptions options;
  std::string stage = "I";
  bool plain = false;
  app.add_option("--config", options.config_path,
                 "TOML config (every field documented in configs/*.toml); with --resume the "
                 "run's own config.toml is used and --config, if given, must equal it");
  app.add_option("--data", options.data_dir,
                 "dataset folder of kind mesh (arapd-data make/import); with --resume the run's "
                 "recorded folder is the default");
  app.add_option("--out", options.run_dir, "run folder (new, or empty; with --resume: existing)")
      ->required();
  app.add_option("--stage", stage, "I: Stage I only; all: Stage I then stages II/III")
      ->check(CLI::IsMember({"I", "all"}))
      ->capture_default_str();
  app.add_flag("--resume", options.resume, "continue the run from checkpoints/last.pt");
  app.add_option("--gpu-backend", options.gpu_backend,
                 "cpu | vulkan | cuda | auto: where networks and geometry kernels run")
      ->check(CLI::IsMember({"cpu", "vulkan", "cuda", "auto"}))
      ->capture_default_str();
  app.add_flag("--plain", plain, "plain progress lines even on a terminal");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }
  options.stage = stage == "all" ? l::Stage::kAll : l::Stage::kI;
  options.terminal = !plain && l::stdout_is_terminal();
  try {
    l::train(options);
    return 0;
  } catch (const arapd::geometry::InputError& e) {
    std::cerr << "arapd-train: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "arapd-train: " << e.what() << "\n";
    return 1;
  }
}
