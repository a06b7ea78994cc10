#pragma once
// Latent codes from a run's generator (paper section "Stage II": z ~ p_sync, and sampling for
// use): the EMA denoiser through EDM's Heun sampler (learn/diffusion/edm.h) or rectified flow's
// Euler steps (learn/diffusion/rectified_flow.h), or z ~ N(0, I) for the ARAPReg baseline's
// "prior" generator.

#include <cstdint>

#include <torch/torch.h>

#include "learn/stages/run_state.h"

namespace arapd::learn {

// `count` raw latent codes (count, d, CPU float): the sampler's centred codes plus latent_mean,
// or prior draws. `steps` > 0 overrides the config's step count. Random numbers from
// `generator`.
torch::Tensor draw_codes(RunState& state, std::int64_t count, int steps, at::Generator& generator);

}  // namespace arapd::learn
