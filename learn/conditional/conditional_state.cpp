#include "learn/conditional/conditional_state.h"

#include <ATen/CPUGeneratorImpl.h>

#include <filesystem>

#include "geometry/core/error.h"
#include "geometry/core/file_util.h"
#include "learn/common/optimizer_utils.h"
#include "learn/common/tensor_convert.h"

namespace arapd::learn {
namespace {

constexpr std::int64_t kConditionalFormat = 1;
// Stream of the conditional model's initial weights beside the run's own seed.
constexpr std::uint64_t kWeightSeedOffset = 0x5eed0c0dULL;

std::unique_ptr<torch::optim::Adam> make_optimizer(ConditionalNet& net, const Config& config) {
  return make_adam(net->parameters(), config.diffusion.lr, 0.0);
}

}  // namespace

ConditionalNetImpl::ConditionalNetImpl(const Config& config, double sigma_data) {
  encoder = register_module("encoder", ConditionEncoder(config.conditional));
  denoiser = register_module(
      "denoiser", EDMPrecond(LatentDenoiser(config.diffusion, config.autoencoder.latent_dim,
                                            config.conditional.width),
                             sigma_data));
}

ConditionalState make_conditional_state(const Config& config, const torch::Tensor& latent_mean,
                                        double sigma_data, const torch::Tensor& data_lo,
                                        const torch::Tensor& data_hi, const torch::Device& device) {
  ConditionalState s;
  s.config = config;
  s.device = device;
  torch::manual_seed(config.run.seed + kWeightSeedOffset);
  s.net = ConditionalNet(config, sigma_data);
  s.ema = ConditionalNet(config, sigma_data);
  {
    torch::NoGradGuard no_grad;
    auto to = s.ema->parameters();
    auto from = s.net->parameters();
    for (std::size_t i = 0; i < to.size(); ++i) to[i].copy_(from[i]);
  }
  s.net->to(device);
  s.ema->to(device);
  s.ema->eval();
  s.optimizer = make_optimizer(s.net, config);
  s.generator = at::make_generator<at::CPUGeneratorImpl>(config.run.seed + kWeightSeedOffset);
  s.latent_mean = latent_mean.to(torch::kCPU, torch::kFloat);
  s.sigma_data = sigma_data;
  s.data_lo = data_lo.to(torch::kCPU, torch::kDouble);
  s.data_hi = data_hi.to(torch::kCPU, torch::kDouble);
  return s;
}

void save_conditional(const std::string& path, ConditionalState& state) {
  torch::serialize::OutputArchive archive, net, ema, optimizer;
  archive.write("format", torch::tensor(kConditionalFormat));
  archive.write("phase", torch::tensor(static_cast<std::int64_t>(state.phase)));
  archive.write("round", torch::tensor(static_cast<std::int64_t>(state.round)));
  archive.write("epoch", torch::tensor(static_cast<std::int64_t>(state.epoch)));
  archive.write("step", torch::tensor(state.step));
  archive.write("generator", state.generator.get_state());
  state.net->save(net);
  state.ema->save(ema);
  state.optimizer->save(optimizer);
  archive.write("net", net);
  archive.write("ema", ema);
  archive.write("optimizer", optimizer);
  archive.write("latent_mean", state.latent_mean);
  write_scalar(archive, "sigma_data", state.sigma_data);
  archive.write("data_lo", state.data_lo);
  archive.write("data_hi", state.data_hi);
  write_scalar(archive, "eta", state.eta);
  write_scalar(archive, "sigma_0", state.sigma_0);
  const bool drawn = state.synthetic_codes.defined();
  archive.write("drawn", torch::tensor(static_cast<std::int64_t>(drawn)));
  if (drawn) {
    archive.write("synthetic_codes", state.synthetic_codes);
    archive.write("synthetic_views", state.synthetic_views);
    archive.write("synthetic_weights", state.synthetic_weights);
    archive.write("synthetic_scores", state.synthetic_scores);
  }
  save_archive_atomically(path, archive);
}

ConditionalState load_conditional(const std::string& path, const Config& config,
                                  const torch::Device& device) {
  if (!std::filesystem::is_regular_file(path))
    throw geometry::InputError("conditional checkpoint '" + path + "': no such file");
  torch::serialize::InputArchive archive;
  try {
    archive.load_from(path);
  } catch (const c10::Error& e) {
    throw geometry::InputError("conditional checkpoint '" + path + "': not readable (" +
                               std::string(e.what_without_backtrace()) + ")");
  }
  torch::Tensor format, phase, round, epoch, step, generator_state, drawn;
  archive.read("format", format);
  if (format.item<std::int64_t>() != kConditionalFormat)
    throw geometry::InputError("conditional checkpoint '" + path + "': format " +
                               std::to_string(format.item<std::int64_t>()) + ", expected " +
                               std::to_string(kConditionalFormat));
  ConditionalState s;
  s.config = config;
  s.device = device;
  archive.read("latent_mean", s.latent_mean);
  s.sigma_data = read_scalar(archive, "sigma_data");
  try {
    torch::serialize::InputArchive part;
    s.net = ConditionalNet(config, s.sigma_data);
    s.ema = ConditionalNet(config, s.sigma_data);
    archive.read("net", part);
    s.net->load(part);
    archive.read("ema", part);
    s.ema->load(part);
    s.net->to(device);
    s.ema->to(device);
    s.ema->eval();
    s.optimizer = make_optimizer(s.net, config);
    archive.read("optimizer", part);
    s.optimizer->load(part);
  } catch (const c10::Error& e) {
    throw geometry::InputError("conditional checkpoint '" + path +
                               "': does not match the config ([diffusion] and [conditional] "
                               "architecture fields): " +
                               std::string(e.what_without_backtrace()));
  }
  archive.read("phase", phase);
  archive.read("round", round);
  archive.read("epoch", epoch);
  archive.read("step", step);
  archive.read("generator", generator_state);
  archive.read("data_lo", s.data_lo);
  archive.read("data_hi", s.data_hi);
  s.eta = read_scalar(archive, "eta");
  s.sigma_0 = read_scalar(archive, "sigma_0");
  archive.read("drawn", drawn);
  if (drawn.item<std::int64_t>() != 0) {
    archive.read("synthetic_codes", s.synthetic_codes);
    archive.read("synthetic_views", s.synthetic_views);
    archive.read("synthetic_weights", s.synthetic_weights);
    archive.read("synthetic_scores", s.synthetic_scores);
  }
  s.phase = static_cast<ConditionalPhase>(phase.item<std::int64_t>());
  s.round = static_cast<int>(round.item<std::int64_t>());
  s.epoch = static_cast<int>(epoch.item<std::int64_t>());
  s.step = step.item<std::int64_t>();
  s.generator = at::make_generator<at::CPUGeneratorImpl>(config.run.seed);
  s.generator.set_state(generator_state);
  return s;
}

torch::Tensor sample_conditional(ConditionalState& state, ConditionalNet& net,
                                 const torch::Tensor& views, at::Generator& generator, int steps,
                                 std::int64_t per_view) {
  torch::NoGradGuard no_grad;
  EdmSchedule schedule = state.schedule();
  if (steps > 0) schedule.steps = steps;
  const bool was_training = net->is_training();
  net->eval();
  torch::Tensor tokens = net->encode(views.to(state.device, torch::kFloat));
  if (per_view > 1) tokens = tokens.repeat_interleave(per_view, 0);
  const torch::Tensor z =
      edm_sample(net->denoiser, tokens.size(0), schedule, generator, state.device, tokens);
  if (was_training) net->train();
  return z.to(torch::kCPU, torch::kFloat) + state.latent_mean;
}

}  // namespace arapd::learn
