#pragma once
// The denoising loss of a run's generator (paper sections "Stage I" and "Stage III", eq.
// Eq:DM:Loss2): EDM's lambda-weighted loss (learn/diffusion/edm.h) or rectified flow's velocity
// regression (learn/diffusion/rectified_flow.h), with the noise levels optionally bounded by
// Stage III's sigma_0.

#include <torch/torch.h>

#include "learn/stages/run_state.h"

namespace arapd::learn {

// The unreduced (B, d) loss of state.denoiser for centred codes z (B, d) on the state's device;
// `sigma_max` bounds the noise levels (Stage III's sigma_0; infinity: none). Random numbers from
// state.generator.
torch::Tensor denoising_loss(RunState& state, const torch::Tensor& z, double sigma_max);

}  // namespace arapd::learn
