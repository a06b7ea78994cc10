#pragma once
// What the training loops of every stage share about their optimizers: Adam over a module's
// parameters, its learning rate, the error for a non-finite loss, and the EMA of weights.

#include <cstdint>
#include <memory>
#include <vector>

#include <torch/torch.h>

namespace arapd::learn {

// Adam over `parameters` with rate lr (> 0) and L2 weight decay (>= 0).
std::unique_ptr<torch::optim::Adam> make_adam(std::vector<torch::Tensor> parameters, double lr,
                                              double weight_decay);

// Sets the rate of every parameter group.
void set_learning_rate(torch::optim::Adam& optimizer, double lr);

// Throws std::runtime_error naming the stage, term, step and epoch (0-based; reported 1-based)
// when value is not finite.
void check_finite(double value, const char* stage, const char* term, std::int64_t step, int epoch);

// ema <- d ema + (1 - d) model over the parameters (same module type), with the warm-up
// d = min(decay, (1 + step) / (10 + step)).
void update_ema(torch::nn::Module& ema, torch::nn::Module& model, double decay, std::int64_t step);

}  // namespace arapd::learn
