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

// EDM's loss (edm_loss) with ln sigma ~ N(p_mean, p_std^2) conditioned on sigma <= sigma_max
// (all levels when sigma_max is infinite), for the conditional model too (`condition` tokens).
torch::Tensor bounded_edm_loss(EDMPrecond& net, const torch::Tensor& z, const EdmSchedule& schedule,
                               at::Generator& generator, double sigma_max,
                               const torch::Tensor& condition = {});

}  // namespace arapd::learn
