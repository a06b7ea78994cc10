#include "learn/diffusion/draw_codes.h"

#include "learn/diffusion/rectified_flow.h"

namespace arapd::learn {

torch::Tensor draw_codes(RunState& state, std::int64_t count, int steps, at::Generator& generator) {
  const int d = state.config.autoencoder.latent_dim;
  if (count == 0) return torch::zeros({0, d});
  switch (state.config.diffusion.generator) {
    case Generator::kPrior:
      return torch::randn({count, d}, generator, torch::TensorOptions().dtype(torch::kFloat));
    case Generator::kRectifiedFlow: {
      const int n = steps > 0 ? steps : state.config.diffusion.steps;
      const torch::Tensor centred =
          rectified_flow_sample(state.denoiser_ema, count, n, generator, state.device);
      return centred.to(torch::kCPU) + state.latent_mean;
    }
    case Generator::kEdm:
      break;
  }
  EdmSchedule schedule = state.schedule();
  if (steps > 0) schedule.steps = steps;
  const torch::Tensor centred =
      edm_sample(state.denoiser_ema, count, schedule, generator, state.device);
  return centred.to(torch::kCPU) + state.latent_mean;
}

}  // namespace arapd::learn
