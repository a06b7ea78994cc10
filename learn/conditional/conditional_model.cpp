#include "learn/conditional/conditional_model.h"

#include <ATen/CPUGeneratorImpl.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>

#include "geometry/core/error.h"
#include "learn/common/placement.h"
#include "learn/common/tensor_convert.h"
#include "learn/conditional/conditional_run.h"
#include "learn/conditional/conditional_state.h"

namespace arapd::learn {
namespace fs = std::filesystem;
using geometry::InputError;

struct ConditionalModel::State {
  TrainedModel base;
  ConditionalState conditional;
  Config config;
  std::string checkpoint;
};

ConditionalModel::ConditionalModel(std::unique_ptr<State> state) : state_(std::move(state)) {}
ConditionalModel::ConditionalModel(ConditionalModel&&) noexcept = default;
ConditionalModel& ConditionalModel::operator=(ConditionalModel&&) noexcept = default;
ConditionalModel::~ConditionalModel() = default;

void ConditionalModel::check_run(const std::string& run_dir) {
  TrainedModel::check_run(run_dir);
  const ConditionalRunFolder f(run_dir);
  if (!fs::is_regular_file(f.final_checkpoint()))
    throw InputError(
        "--run '" + run_dir + "': no conditional model (" + f.final_checkpoint().string() +
        (fs::is_regular_file(f.last())
             ? " is missing: its training has not finished; continue it with arapd-train "
               "--stage conditional --run " +
                   run_dir + " --resume)"
             : " is missing); train one with arapd-train --stage conditional --run " + run_dir +
                   ")"));
}

ConditionalModel ConditionalModel::load(const std::string& run_dir, gpu::BackendKind gpu_backend) {
  check_run(run_dir);
  const ConditionalRunFolder f(run_dir);
  const BaseCheckpoint base = read_base_checkpoint(f);
  check_base_unchanged(f, base);
  const Placement placement = decide_placement(gpu_backend);
  auto state = std::make_unique<State>(
      State{TrainedModel::load(run_dir, placement, base.name), ConditionalState{}, Config{}, ""});
  state->config = read_config(f.config().string());
  state->checkpoint = f.final_checkpoint().string();
  state->conditional = load_conditional(state->checkpoint, state->config, placement.network);
  return ConditionalModel(std::move(state));
}

TrainedModel& ConditionalModel::base() {
  return state_->base;
}
const Config& ConditionalModel::config() const {
  return state_->config;
}
const std::string& ConditionalModel::checkpoint_path() const {
  return state_->checkpoint;
}

std::vector<std::string> ConditionalModel::check_scan(const geometry::MatrixX3d& scan,
                                                      const std::string& name) const {
  const ConditionalConfig& c = state_->config.conditional;
  const std::int64_t least = std::max(16, c.tokens);
  if (scan.rows() < least)
    throw InputError(name + ": " + std::to_string(scan.rows()) + " points; a scan needs at least " +
                     std::to_string(least) + " (the model was trained on views of " +
                     std::to_string(c.view_points) + ")");
  for (geometry::Index i = 0; i < scan.rows(); ++i)
    if (!scan.row(i).allFinite())
      throw InputError(name + ": point " + std::to_string(i) + " is not finite (NaN or Inf)");
  const auto lo_t = state_->conditional.data_lo, hi_t = state_->conditional.data_hi;
  const Eigen::Vector3d lo(lo_t[0].item<double>(), lo_t[1].item<double>(), lo_t[2].item<double>());
  const Eigen::Vector3d hi(hi_t[0].item<double>(), hi_t[1].item<double>(), hi_t[2].item<double>());
  const double diagonal = (hi - lo).norm();
  const Eigen::Vector3d slo = scan.colwise().minCoeff().transpose();
  const Eigen::Vector3d shi = scan.colwise().maxCoeff().transpose();
  const double extent = (shi - slo).norm();
  auto box = [](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
    std::ostringstream s;
    s << "[" << a.x() << ", " << a.y() << ", " << a.z() << "] .. [" << b.x() << ", " << b.y()
      << ", " << b.z() << "]";
    return s.str();
  };
  const Eigen::Vector3d margin = Eigen::Vector3d::Constant(0.5 * diagonal);
  if ((slo.array() < (lo - margin).array()).any() || (shi.array() > (hi + margin).array()).any() ||
      extent > 1.5 * diagonal)
    throw InputError(name + ": the scan spans " + box(slo, shi) +
                     ", outside the training shapes' box " + box(lo, hi) +
                     " grown by half its diagonal; expected a scan in the collection's units and "
                     "frame");
  std::vector<std::string> warnings;
  if (extent < 0.05 * diagonal)
    warnings.push_back(name + ": the scan spans " + std::to_string(extent) +
                       ", under 5% of the training shapes' extent " + std::to_string(diagonal) +
                       "; the completions follow the prior more than the scan");
  if (scan.rows() < c.view_points / 4)
    warnings.push_back(name + ": " + std::to_string(scan.rows()) +
                       " points, far fewer than the training views' " +
                       std::to_string(c.view_points) + "; points are repeated to fill the view");
  return warnings;
}

Eigen::MatrixXd ConditionalModel::complete_codes(const geometry::MatrixX3d& scan,
                                                 std::int64_t count, std::uint64_t seed,
                                                 int sampler_steps) {
  check_scan(scan, "scan");
  if (count < 1)
    throw InputError("completions: count is " + std::to_string(count) + ", expected >= 1");
  ConditionalState& s = state_->conditional;
  const std::int64_t P = state_->config.conditional.view_points, n = scan.rows();
  at::Generator generator = at::make_generator<at::CPUGeneratorImpl>(seed);
  // The encoder's view: view_points of the scan's points.
  torch::Tensor rows;
  if (n >= P) {
    rows = torch::randperm(n, generator, torch::kLong).narrow(0, 0, P);
  } else {
    rows = torch::cat(
        {torch::arange(n, torch::kLong), torch::randint(n, {P - n}, generator, torch::kLong)});
  }
  const torch::Tensor points = to_tensor(scan, torch::kCPU)[0].index_select(0, rows);
  const torch::Tensor codes =
      sample_conditional(s, s.ema, points.unsqueeze(0), generator, sampler_steps, count);
  const torch::Tensor c = codes.to(torch::kDouble).contiguous();
  return Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
      c.data_ptr<double>(), c.size(0), c.size(1));
}

PartialView ConditionalModel::test_view(const geometry::MatrixX3d& shape, std::int64_t shape_index,
                                        int view) const {
  return make_partial_view(shape, state_->base.template_mesh().F, shape_index, view,
                           state_->config.conditional, state_->config.run.seed, ViewStream::kTest);
}

}  // namespace arapd::learn
