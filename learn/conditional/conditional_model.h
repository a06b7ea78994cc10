#pragma once
// A run's trained conditional model, loaded for use (`arapd-complete`, `arapd-eval
// --conditional`; paper section "Conditional Generation"): the run's decoder (TrainedModel) and
// RUN/conditional/final.pt's condition encoder and EMA conditional denoiser. No LibTorch in this
// header.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "geometry/core/types.h"
#include "gpu/backend.h"
#include "learn/common/config.h"
#include "learn/conditional/views.h"
#include "learn/stages/model.h"

namespace arapd::learn {

class ConditionalModel {
 public:
  // What load() checks before reading anything: RUN loads as a trained run and holds a finished
  // conditional model, else InputError saying which command trains one.
  static void check_run(const std::string& run_dir);
  // Loads RUN's decoder (the checkpoint the conditional model was trained against, which must
  // be unchanged) and RUN/conditional/final.pt. Throws InputError as check_run, and naming the
  // file when anything is unreadable.
  static ConditionalModel load(const std::string& run_dir,
                               gpu::BackendKind gpu_backend = gpu::BackendKind::kCpu);

  ConditionalModel(ConditionalModel&&) noexcept;
  ConditionalModel& operator=(ConditionalModel&&) noexcept;
  ~ConditionalModel();

  TrainedModel& base();
  const Config& config() const;  // RUN/conditional/config.toml
  const std::string& checkpoint_path() const;

  // The checks a scan gets before completion, in the collection's units and frame: at least
  // max(16, conditional.tokens) points, every coordinate finite, and the scan inside the
  // training shapes' bounding box grown by half its diagonal, with an extent at most 1.5 times
  // that diagonal (a scan in millimetres or another frame fails). Throws InputError naming
  // `name` and what was expected; returns warnings (a scan covering under 5% of the shapes'
  // extent, or with far fewer points than the training views).
  std::vector<std::string> check_scan(const geometry::MatrixX3d& scan,
                                      const std::string& name) const;

  // `count` raw codes (count by d) of completions of one scan (checked as check_scan): the scan
  // brought to conditional.view_points points (a seeded random subset, or every point plus
  // seeded repeats when it has fewer), encoded, and `count` draws of the conditional EMA
  // denoiser (EDM's Heun sampler; sampler_steps > 0 overrides diffusion.steps).
  Eigen::MatrixXd complete_codes(const geometry::MatrixX3d& scan, std::int64_t count,
                                 std::uint64_t seed, int sampler_steps = 0);

  // View `view` of collection shape `shape_index` from the test stream (never a training view).
  PartialView test_view(const geometry::MatrixX3d& shape, std::int64_t shape_index, int view) const;

 private:
  struct State;
  explicit ConditionalModel(std::unique_ptr<State> state);
  std::unique_ptr<State> state_;
};

}  // namespace arapd::learn
