#include "learn/common/optimizer_utils.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace arapd::learn {

std::unique_ptr<torch::optim::Adam> make_adam(std::vector<torch::Tensor> parameters, double lr,
                                              double weight_decay) {
  return std::make_unique<torch::optim::Adam>(
      std::move(parameters), torch::optim::AdamOptions(lr).weight_decay(weight_decay));
}

void set_learning_rate(torch::optim::Adam& optimizer, double lr) {
  for (auto& group : optimizer.param_groups())
    static_cast<torch::optim::AdamOptions&>(group.options()).lr(lr);
}

void check_finite(double value, const char* stage, const char* term, std::int64_t step, int epoch) {
  if (std::isfinite(value)) return;
  std::ostringstream message;
  message << stage << ": the loss term '" << term << "' is " << value << " at step " << step
          << " (epoch " << epoch + 1 << "); stopping (lower the learning rate, check the data)";
  throw std::runtime_error(message.str());
}

// EMA with the usual warm-up, so the average does not remember the initial weights for
// ~1 / (1 - decay) steps: decay_t = min(decay, (1 + t) / (10 + t)).
void update_ema(torch::nn::Module& ema, torch::nn::Module& model, double decay, std::int64_t step) {
  torch::NoGradGuard no_grad;
  const double d = std::min(decay, (1.0 + step) / (10.0 + step));
  auto ema_params = ema.parameters();
  auto params = model.parameters();
  for (std::size_t i = 0; i < params.size(); ++i) ema_params[i].mul_(d).add_(params[i], 1.0 - d);
}

}  // namespace arapd::learn
