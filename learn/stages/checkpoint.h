#pragma once
// A run's checkpoint (learn/stages/run_state.h): the modules, optimizers, EMA, RNG state, step
// counters, training codes and the alternation's measurements, in one LibTorch archive.
// Internal to learn/ and its tests; programs use learn/stages/train.h.

#include <string>

#include <torch/torch.h>

#include "learn/common/config.h"
#include "learn/stages/run_state.h"

namespace arapd::learn {

// Writes one archive to `path` atomically (temporary name, then rename).
void save_checkpoint(const std::string& path, RunState& state);
// Reads a checkpoint written by save_checkpoint with the same architecture fields in `config`.
// Throws geometry::InputError naming the file when it is missing or unreadable.
RunState load_checkpoint(const std::string& path, const Config& config,
                         const torch::Device& device);

}  // namespace arapd::learn
