#pragma once
// `arapd-train --stage conditional --run RUN`'s library entry (paper section "Conditional
// Generation"; DESIGN.md section 2). No LibTorch in this header.
//
// With the decoder of a run fixed (RUN/checkpoints/final.pt, or stage1.pt for a Stage I run),
// a conditional latent model is trained on the run's training codes, each paired with partial
// views of its shape (learn/conditional/views.h): conditional.epochs epochs of the EDM loss
// (the first term of eq. Eq:DM:Loss3), then conditional.rounds rounds, each drawing p_sync^c
// (synthetic_factor * N codes from the current conditional EMA model, each conditioned on a
// random training view), scoring them with Stage III's r_deform and w(z) = exp(-r^2 / 2 eta^2)
// (eta the median r_deform of the training codes, sigma_0 as Stage III's), and training
// conditional.round_epochs epochs on the data term plus mu (synthetic_weight) times the
// w-weighted term with sigma <= sigma_0, conditioned on the view that drew each code
// (conditional.latent_weighting = false: the data term only, the same epochs).
//
// RUN/conditional/ holds: config.toml (the run's config with the --set overrides), run.json
// (the base checkpoint it was trained against: name, bytes, modification time), log.jsonl (one
// line per epoch and per draw of p_sync^c), view_directions.npy (the training views'
// directions, (N * views, 3), row j * views + k: view k of training shape j), last.pt (the
// latest checkpoint) and final.pt (every round finished: what arapd-complete and arapd-eval
// --conditional load). A killed run continues with resume and ends where an uninterrupted one
// ends (weights, optimizer, EMA, RNG and the round's p_sync^c are in the checkpoint).

#include <iosfwd>
#include <string>
#include <vector>

#include "gpu/backend.h"

namespace arapd::learn {

struct ConditionalTrainOptions {
  std::string run_dir;  // a run with Stage I finished (mesh path)
  // "conditional.field=value" assignments over the run's config (only [conditional]: the
  // decoder and the run's latent space are fixed). Not allowed with resume.
  std::vector<std::string> overrides;
  bool resume = false;  // continue from RUN/conditional/last.pt
  gpu::BackendKind gpu_backend = gpu::BackendKind::kCpu;
  std::ostream* out = nullptr;  // progress and messages (nullptr: std::cout)
  bool terminal = false;
  // Tests: stop as if killed after this many epochs of this call (TrainingStopped). < 0: never.
  int stop_after_epochs = -1;
};

struct ConditionalTrainSummary {
  int data_epochs = 0;          // epochs of the data phase completed
  int rounds = 0;               // rounds completed
  double loss = 0.0;            // mean data-term loss of the last epoch
  double synthetic_loss = 0.0;  // mean weighted synthetic loss of the last round epoch
  double mean_weight = 0.0;     // mean w(z) of the last p_sync^c
  double seconds = 0.0;         // wall time of this call
  std::string checkpoint;       // the last checkpoint written
};

// Trains (or resumes) RUN's conditional model. Throws geometry::InputError for a bad run folder,
// an implicit run, a config the conditional model cannot use or bad overrides (nothing is
// created then), std::runtime_error for a non-finite loss, TrainingStopped (learn/stages/
// train.h) for stop_after_epochs.
ConditionalTrainSummary train_conditional(const ConditionalTrainOptions& options);

}  // namespace arapd::learn
