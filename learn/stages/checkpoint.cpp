#include "learn/stages/checkpoint.h"

#include <ATen/CPUGeneratorImpl.h>

#include <filesystem>

#include "geometry/core/error.h"
#include "geometry/core/file_util.h"
#include "learn/common/optimizer_utils.h"
#include "learn/common/tensor_convert.h"
#include "learn/stages/stage_one.h"

namespace arapd::learn {
namespace {

constexpr std::int64_t kCheckpointFormat = 1;

}  // namespace

void save_checkpoint(const std::string& path, RunState& state) {
  torch::serialize::OutputArchive archive;
  archive.write("format", torch::tensor(kCheckpointFormat));
  archive.write("phase", torch::tensor(static_cast<std::int64_t>(state.phase)));
  archive.write("epoch", torch::tensor(static_cast<std::int64_t>(state.epoch)));
  archive.write("step", torch::tensor(state.step));
  archive.write("generator", state.generator.get_state());
  archive.write("train_indices", torch::tensor(state.train_indices, torch::kLong));
  // The shape model: the mesh hierarchy and autoencoder, or the implicit autoencoder (its
  // module holds the sampling box).
  archive.write("implicit", torch::tensor(static_cast<std::int64_t>(state.is_implicit())));
  if (!state.is_implicit()) write_hierarchy(archive, state.hierarchy);
  torch::serialize::OutputArchive autoencoder, autoencoder_optimizer, denoiser, denoiser_ema,
      denoiser_optimizer;
  if (state.is_implicit())
    state.implicit->save(autoencoder);
  else
    state.autoencoder->save(autoencoder);
  state.autoencoder_optimizer->save(autoencoder_optimizer);
  state.denoiser->save(denoiser);
  state.denoiser_ema->save(denoiser_ema);
  state.denoiser_optimizer->save(denoiser_optimizer);
  archive.write("autoencoder", autoencoder);
  archive.write("autoencoder_optimizer", autoencoder_optimizer);
  archive.write("denoiser", denoiser);
  archive.write("denoiser_ema", denoiser_ema);
  archive.write("denoiser_optimizer", denoiser_optimizer);
  archive.write("codes", state.codes.to(torch::kCPU));
  archive.write("latent_mean", state.latent_mean.to(torch::kCPU));
  write_scalar(archive, "sigma_data", state.sigma_data);
  archive.write("round", torch::tensor(static_cast<std::int64_t>(state.round)));
  write_scalar(archive, "sigma_0", state.sigma_0);
  write_scalar(archive, "eta", state.eta);
  const int d = state.config.autoencoder.latent_dim;
  archive.write("synthetic_codes", state.synthetic_codes.defined()
                                       ? state.synthetic_codes.to(torch::kCPU)
                                       : torch::zeros({0, d}));
  archive.write("synthetic_weights", state.synthetic_weights.defined()
                                         ? state.synthetic_weights.to(torch::kCPU)
                                         : torch::zeros({0}));
  archive.write("synthetic_scores", state.synthetic_scores.defined()
                                        ? state.synthetic_scores.to(torch::kCPU)
                                        : torch::zeros({0}));
  save_archive_atomically(path, archive);
}

RunState load_checkpoint(const std::string& path, const Config& config,
                         const torch::Device& device) {
  if (!std::filesystem::is_regular_file(path))
    throw geometry::InputError("checkpoint '" + path + "': no such file");
  torch::serialize::InputArchive archive;
  try {
    archive.load_from(path);
  } catch (const c10::Error& e) {
    throw geometry::InputError("checkpoint '" + path + "': not a readable checkpoint (" +
                               std::string(e.what_without_backtrace()) + ")");
  }
  torch::Tensor format, phase, epoch, step, generator_state, train_indices;
  archive.read("format", format);
  if (format.item<std::int64_t>() != kCheckpointFormat)
    throw geometry::InputError("checkpoint '" + path + "': format " +
                               std::to_string(format.item<std::int64_t>()) + ", expected " +
                               std::to_string(kCheckpointFormat));
  RunState state;
  state.config = config;
  state.device = device;
  // Checkpoints from before the implicit path have no "implicit" entry: mesh runs.
  torch::Tensor implicit_flag;
  const bool implicit =
      archive.try_read("implicit", implicit_flag) && implicit_flag.item<std::int64_t>() != 0;
  if (implicit != state.is_implicit())
    throw geometry::InputError("checkpoint '" + path + "': holds " +
                               (implicit ? "an implicit" : "a mesh") +
                               " autoencoder but the run's config has autoencoder.architecture = " +
                               (state.is_implicit() ? "\"implicit\"" : "a mesh architecture"));
  try {
    torch::serialize::InputArchive part;
    if (implicit) {
      state.implicit = ImplicitAutoencoder(config, torch::zeros({3}), torch::ones({3}));
      archive.read("autoencoder", part);
      state.implicit->load(part);
      state.implicit->to(device);
    } else {
      state.hierarchy = read_hierarchy(archive);
      const auto n = state.hierarchy.num_vertices(0);
      state.autoencoder = MeshAutoencoder(config.autoencoder, state.hierarchy, torch::zeros({n, 3}),
                                          torch::ones({n, 3}), device);
      archive.read("autoencoder", part);
      state.autoencoder->load(part);
    }
    state.denoiser = make_denoiser(config, 0.5, device);
    state.denoiser_ema = make_denoiser(config, 0.5, device);
    archive.read("denoiser", part);
    state.denoiser->load(part);
    archive.read("denoiser_ema", part);
    state.denoiser_ema->load(part);
    state.autoencoder_optimizer =
        make_adam(implicit ? state.implicit->parameters() : state.autoencoder->parameters(),
                  config.autoencoder.lr, config.autoencoder.weight_decay);
    state.denoiser_optimizer = make_adam(state.denoiser->parameters(), config.diffusion.lr, 0.0);
    archive.read("autoencoder_optimizer", part);
    state.autoencoder_optimizer->load(part);
    archive.read("denoiser_optimizer", part);
    state.denoiser_optimizer->load(part);
  } catch (const c10::Error& e) {
    throw geometry::InputError("checkpoint '" + path +
                               "': does not match the run's config (architecture fields): " +
                               std::string(e.what_without_backtrace()));
  }
  archive.read("phase", phase);
  archive.read("epoch", epoch);
  archive.read("step", step);
  archive.read("generator", generator_state);
  archive.read("train_indices", train_indices);
  archive.read("codes", state.codes);
  archive.read("latent_mean", state.latent_mean);
  state.sigma_data = read_scalar(archive, "sigma_data");
  // The alternation's fields; absent from checkpoints of Stage I runs written before it existed.
  torch::Tensor round;
  if (archive.try_read("round", round)) {
    state.round = static_cast<int>(round.item<std::int64_t>());
    state.sigma_0 = read_scalar(archive, "sigma_0");
    state.eta = read_scalar(archive, "eta");
    archive.read("synthetic_codes", state.synthetic_codes);
    archive.read("synthetic_weights", state.synthetic_weights);
    archive.read("synthetic_scores", state.synthetic_scores);
  }
  state.phase = static_cast<Phase>(phase.item<std::int64_t>());
  state.epoch = static_cast<int>(epoch.item<std::int64_t>());
  state.step = step.item<std::int64_t>();
  state.generator = at::make_generator<at::CPUGeneratorImpl>(config.run.seed);
  state.generator.set_state(generator_state);
  train_indices = train_indices.contiguous();
  state.train_indices.assign(train_indices.data_ptr<std::int64_t>(),
                             train_indices.data_ptr<std::int64_t>() + train_indices.numel());
  return state;
}

}  // namespace arapd::learn
