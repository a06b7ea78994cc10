#pragma once
// The conditional model's folder inside a run (learn/conditional/train_conditional.h) and the
// record of the run checkpoint it was trained against, shared by training and loading.
// Internal to learn/ and its tests.

#include <cstdint>
#include <filesystem>
#include <string>

namespace arapd::learn {

struct ConditionalRunFolder {
  explicit ConditionalRunFolder(const std::string& run_dir) : run(run_dir) {}
  std::filesystem::path run;  // the run folder RUN
  std::filesystem::path root() const { return run / "conditional"; }
  std::filesystem::path run_config() const { return run / "config.toml"; }
  std::filesystem::path config() const { return root() / "config.toml"; }
  std::filesystem::path info() const { return root() / "run.json"; }
  std::filesystem::path log() const { return root() / "log.jsonl"; }
  std::filesystem::path last() const { return root() / "last.pt"; }
  std::filesystem::path final_checkpoint() const { return root() / "final.pt"; }
  std::filesystem::path directions() const { return root() / "view_directions.npy"; }
};

// The run checkpoint whose decoder (and training codes) the conditional model was trained on.
struct BaseCheckpoint {
  std::string path;          // RUN/checkpoints/<name>.pt
  std::string name;          // "final" or "stage1"
  std::uintmax_t bytes = 0;  // its size and the FNV-1a hash of its bytes: a later
  std::uint64_t hash = 0;    // --stage all or --resume changes them
};

// Identifies the checkpoint at `path` (reads it whole).
BaseCheckpoint identify(const std::string& path);
// The record in RUN/conditional/run.json; InputError naming the file when absent or malformed.
BaseCheckpoint read_base_checkpoint(const ConditionalRunFolder& folder);
// InputError when the recorded checkpoint is gone or its bytes changed since (the decoder the
// conditional model was trained for is not the run's any more), naming the command to retrain.
void check_base_unchanged(const ConditionalRunFolder& folder, const BaseCheckpoint& recorded);
// The data folder of the run (RUN/run.json "data").
std::string run_data_dir(const ConditionalRunFolder& folder);

}  // namespace arapd::learn
