#pragma once
// `arapd-train`'s library entry (DESIGN.md section 6; paper section "Stage I: Pretraining").
// No LibTorch in this header: programs include it without the heavy headers.
//
// A run folder RUN holds:
//   config.toml          the configuration, copied in at the start (the run's source of truth)
//   run.json             the data folder and the stage asked for
//   log.jsonl            one JSON object per epoch and per event (stage, phase, epoch, loss, ...)
//   checkpoints/last.pt  the latest checkpoint (atomic: written to a temporary name, renamed);
//                        the folder itself appears only with its epoch-0 checkpoint in it
//   checkpoints/stage1.pt  Stage I finished: autoencoder, hierarchy, codes, denoiser, EMA
//   checkpoints/round_NN.pt  round NN of the alternation finished (--stage all)
//   checkpoints/final.pt   every round finished: what arapd-sample and arapd-eval load
// Checkpoints hold the modules, the optimizers, the EMA, the RNG state and the step counters,
// so `resume` continues a killed run and ends where an uninterrupted run with the same seed ends.

#include <iosfwd>
#include <stdexcept>
#include <string>
#include <vector>

#include "gpu/backend.h"

namespace arapd::learn {

enum class Stage {
  kDefault,  // a new run: kI; a resumed run: the stage it was started with
  kI,        // Stage I: autoencoder epochs, encode the training set, latent diffusion epochs
  kAll,      // Stage I then stages.rounds rounds of Stage II (decoder) and III (diffusion)
};

struct TrainOptions {
  std::string config_path;  // TOML config; may be empty with resume (RUN/config.toml is used)
  std::string data_dir;     // dataset folder (DESIGN.md section 4); empty with resume = recorded
  std::string run_dir;      // the run folder (must not exist or be empty unless resume)
  Stage stage = Stage::kDefault;
  // "section.field=value" assignments over the config (learn/common/config.h parse_config); a new
  // run's RUN/config.toml holds the merged result. Not allowed with resume.
  std::vector<std::string> overrides;
  // A Table 1 variant applied to the merged config of a new run (learn/common/variant.h:
  // "NoReg", "ARAPReg", ...; empty or "ARAPDiffusion": the config as it is). Not allowed with
  // resume.
  std::string variant;
  bool resume = false;  // continue from RUN/checkpoints/last.pt
  // Where networks and kernels run (learn/common/placement.h decides; run.json records it).
  gpu::BackendKind gpu_backend = gpu::BackendKind::kCpu;
  std::ostream* out = nullptr;  // progress and messages (nullptr: std::cout)
  bool terminal = false;        // redraw a progress bar (true) or print plain lines
  // Tests: stop as if killed after this many epochs have run in this call (no checkpoint is
  // written at the stop beyond the periodic ones). < 0: never.
  int stop_after_epochs = -1;
};

struct TrainSummary {
  int autoencoder_epochs = 0;        // epochs of the autoencoder phase completed
  int diffusion_epochs = 0;          // epochs of the latent diffusion phase completed
  double autoencoder_loss = 0.0;     // mean reconstruction loss of the last epoch
  double diffusion_loss = 0.0;       // mean EDM loss of the last epoch
  double sigma_data = 0.0;           // measured std of the centred training codes
  double autoencoder_seconds = 0.0;  // wall time of the autoencoder epochs run in this call
  double diffusion_seconds = 0.0;    // wall time of the diffusion epochs run in this call
  double decoder_seconds = 0.0;      // wall time of the Stage II epochs run in this call
  double latent_seconds = 0.0;       // wall time of the Stage III epochs run in this call
  int rounds = 0;                    // alternation rounds finished in this call
  int completed_rounds = 0;          // alternation rounds finished in the run
  double seconds = 0.0;              // wall time of this call
  std::string checkpoint;            // path of the last checkpoint written
};

// Thrown when TrainOptions::stop_after_epochs stops a run.
class TrainingStopped : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Runs (or resumes) training. Throws geometry::InputError for bad options, config, data or run
// folder (nothing is created then), std::runtime_error for a non-finite loss (naming the step
// and the term) and TrainingStopped for stop_after_epochs.
TrainSummary train(const TrainOptions& options);

}  // namespace arapd::learn
