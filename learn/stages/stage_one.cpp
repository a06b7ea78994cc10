#include "learn/stages/stage_one.h"

#include <ATen/CPUGeneratorImpl.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <limits>
#include <sstream>

#include "geometry/core/error.h"
#include "geometry/core/file_util.h"
#include "learn/common/tensor_convert.h"
#include "learn/diffusion/rectified_flow.h"

namespace arapd::learn {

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
void update_ema(EDMPrecond& ema, EDMPrecond& model, double decay, std::int64_t step) {
  torch::NoGradGuard no_grad;
  const double d = std::min(decay, (1.0 + step) / (10.0 + step));
  auto ema_params = ema->parameters();
  auto params = model->parameters();
  for (std::size_t i = 0; i < params.size(); ++i) ema_params[i].mul_(d).add_(params[i], 1.0 - d);
}

namespace {

constexpr std::int64_t kCheckpointFormat = 1;

torch::optim::Adam make_adam(std::vector<torch::Tensor> parameters, double lr,
                             double weight_decay) {
  return torch::optim::Adam(std::move(parameters),
                            torch::optim::AdamOptions(lr).weight_decay(weight_decay));
}

// Step decay: lr_0 * decay^floor(epoch / every), a function of the epoch so a resumed run gets
// the same rate.
double autoencoder_learning_rate(const AutoencoderConfig& c, int epoch) {
  return c.lr * std::pow(c.lr_decay, epoch / c.lr_decay_every);
}

void copy_weights(EDMPrecond& to, EDMPrecond& from) {
  torch::NoGradGuard no_grad;
  auto a = to->parameters();
  auto b = from->parameters();
  for (std::size_t i = 0; i < a.size(); ++i) a[i].copy_(b[i]);
  auto c = to->buffers();
  auto e = from->buffers();
  for (std::size_t i = 0; i < c.size(); ++i) c[i].copy_(e[i]);
}

void set_sigma_data(EDMPrecond& net, double sigma_data) {
  torch::NoGradGuard no_grad;
  for (auto& item : net->named_buffers(/*recurse=*/false))
    if (item.key() == "sigma_data") item.value().fill_(sigma_data);
}

}  // namespace

EDMPrecond make_denoiser(const Config& config, double sigma_data, const torch::Device& device) {
  EDMPrecond net(LatentDenoiser(config.diffusion, config.autoencoder.latent_dim), sigma_data);
  net->to(device);
  return net;
}

StageOneState make_stage_one(const Config& config, const geometry::TriMesh& template_mesh,
                             const torch::Tensor& training_shapes,
                             std::vector<std::int64_t> train_indices, const torch::Device& device) {
  StageOneState state;
  state.config = config;
  state.device = device;
  state.train_indices = std::move(train_indices);
  state.hierarchy = config.autoencoder.architecture == AutoencoderArchitecture::kChebyshev
                        ? build_mesh_hierarchy(template_mesh, config.autoencoder.pooling)
                        : build_mesh_hierarchy(template_mesh, {});
  // All weights are drawn here, from the seed, so a resumed run never re-draws any.
  torch::manual_seed(config.run.seed);
  auto [mean, std] = vertex_statistics(training_shapes.to(torch::kCPU));
  state.autoencoder = MeshAutoencoder(config.autoencoder, state.hierarchy, mean, std, device);
  state.denoiser = make_denoiser(config, 0.5, device);
  state.denoiser_ema = make_denoiser(config, 0.5, device);
  copy_weights(state.denoiser_ema, state.denoiser);
  state.autoencoder_optimizer = std::make_unique<torch::optim::Adam>(make_adam(
      state.autoencoder->parameters(), config.autoencoder.lr, config.autoencoder.weight_decay));
  state.denoiser_optimizer = std::make_unique<torch::optim::Adam>(
      make_adam(state.denoiser->parameters(), config.diffusion.lr, 0.0));
  state.generator = at::make_generator<at::CPUGeneratorImpl>(config.run.seed);
  const int d = config.autoencoder.latent_dim;
  state.codes = torch::zeros({0, d});
  state.latent_mean = torch::zeros({d});
  return state;
}

void save_checkpoint(const std::string& path, StageOneState& state) {
  torch::serialize::OutputArchive archive;
  archive.write("format", torch::tensor(kCheckpointFormat));
  archive.write("phase", torch::tensor(static_cast<std::int64_t>(state.phase)));
  archive.write("epoch", torch::tensor(static_cast<std::int64_t>(state.epoch)));
  archive.write("step", torch::tensor(state.step));
  archive.write("generator", state.generator.get_state());
  archive.write("train_indices", torch::tensor(state.train_indices, torch::kLong));
  write_hierarchy(archive, state.hierarchy);
  torch::serialize::OutputArchive autoencoder, autoencoder_optimizer, denoiser, denoiser_ema,
      denoiser_optimizer;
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
  geometry::detail::write_atomically(path, [&](const std::string& temporary) {
    archive.save_to(temporary);
    return true;
  });
}

StageOneState load_checkpoint(const std::string& path, const Config& config,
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
  StageOneState state;
  state.config = config;
  state.device = device;
  state.hierarchy = read_hierarchy(archive);
  const auto n = state.hierarchy.num_vertices(0);
  try {
    state.autoencoder = MeshAutoencoder(config.autoencoder, state.hierarchy, torch::zeros({n, 3}),
                                        torch::ones({n, 3}), device);
    state.denoiser = make_denoiser(config, 0.5, device);
    state.denoiser_ema = make_denoiser(config, 0.5, device);
    torch::serialize::InputArchive part;
    archive.read("autoencoder", part);
    state.autoencoder->load(part);
    archive.read("denoiser", part);
    state.denoiser->load(part);
    archive.read("denoiser_ema", part);
    state.denoiser_ema->load(part);
    state.autoencoder_optimizer = std::make_unique<torch::optim::Adam>(make_adam(
        state.autoencoder->parameters(), config.autoencoder.lr, config.autoencoder.weight_decay));
    state.denoiser_optimizer = std::make_unique<torch::optim::Adam>(
        make_adam(state.denoiser->parameters(), config.diffusion.lr, 0.0));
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

void train_autoencoder(StageOneState& state, const torch::Tensor& training_shapes,
                       const EpochCallback& on_epoch) {
  const AutoencoderConfig& c = state.config.autoencoder;
  const std::int64_t count = training_shapes.size(0);
  state.autoencoder->train();
  while (state.epoch < c.epochs) {
    const auto start = std::chrono::steady_clock::now();
    set_learning_rate(*state.autoencoder_optimizer, autoencoder_learning_rate(c, state.epoch));
    // Seeded batching: a permutation per epoch from the run's generator.
    const torch::Tensor order = torch::randperm(count, state.generator, torch::kLong);
    double loss_sum = 0.0;
    for (std::int64_t begin = 0; begin < count; begin += c.batch_size) {
      const torch::Tensor batch_indices =
          order.narrow(0, begin, std::min<std::int64_t>(c.batch_size, count - begin))
              .to(state.device);
      const torch::Tensor batch = training_shapes.index_select(0, batch_indices);
      state.autoencoder_optimizer->zero_grad();
      const AutoencoderLoss terms = autoencoder_loss(state, batch);
      const double value = terms.reconstruction.item<double>();
      check_finite(
          value, "stage I autoencoder",
          c.loss == ReconstructionLoss::kL1 ? "reconstruction (l1)" : "reconstruction (l2)",
          state.step, state.epoch);
      torch::Tensor loss = terms.reconstruction;
      if (c.variational) {
        check_finite(terms.kl.item<double>(), "stage I autoencoder", "KL", state.step, state.epoch);
        loss = loss + c.kl_weight * terms.kl;
      }
      loss.backward();
      state.autoencoder_optimizer->step();
      ++state.step;
      loss_sum += value * batch.size(0);
    }
    ++state.epoch;
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (on_epoch)
      on_epoch(Phase::kAutoencoder, state.epoch, loss_sum / count, double(count), seconds);
  }
}

torch::Tensor encode_shapes(StageOneState& state, const torch::Tensor& shapes) {
  torch::NoGradGuard no_grad;
  std::vector<torch::Tensor> parts;
  const std::int64_t count = shapes.size(0);
  const std::int64_t batch = std::max(1, state.config.autoencoder.batch_size);
  for (std::int64_t begin = 0; begin < count; begin += batch)
    parts.push_back(
        state.autoencoder->encode(shapes.narrow(0, begin, std::min(batch, count - begin))));
  return torch::cat(parts).to(torch::kCPU, torch::kFloat);
}

void encode_training_set(StageOneState& state, const torch::Tensor& training_shapes) {
  torch::NoGradGuard no_grad;
  state.autoencoder->eval();
  state.codes = encode_shapes(state, training_shapes);
  state.latent_mean = state.codes.mean(0);
  // EDM's sigma_data: the std of the data the denoiser sees (centred codes), over all entries.
  const double sigma = (state.codes - state.latent_mean).square().mean().sqrt().item<double>();
  if (!(sigma > 0.0) || !std::isfinite(sigma))
    throw std::runtime_error("stage I: the training codes have std " + std::to_string(sigma) +
                             "; the autoencoder collapsed (all shapes encode alike)");
  state.sigma_data = sigma;
  set_sigma_data(state.denoiser, sigma);
  copy_weights(state.denoiser_ema, state.denoiser);
  state.autoencoder->train();
  state.phase = Phase::kDiffusion;
  state.epoch = 0;
  state.step = 0;
}

void train_diffusion(StageOneState& state, const EpochCallback& on_epoch) {
  const DiffusionConfig& c = state.config.diffusion;
  const torch::Tensor centred = (state.codes - state.latent_mean).to(state.device);
  const std::int64_t count = centred.size(0);
  state.denoiser->train();
  set_learning_rate(*state.denoiser_optimizer, c.lr);
  while (state.epoch < c.epochs) {
    const auto start = std::chrono::steady_clock::now();
    double loss_sum = 0.0;
    std::int64_t seen = 0;
    for (int pass = 0; pass < c.repeats; ++pass) {
      const torch::Tensor order = torch::randperm(count, state.generator, torch::kLong);
      for (std::int64_t begin = 0; begin < count; begin += c.batch_size) {
        const std::int64_t size = std::min<std::int64_t>(c.batch_size, count - begin);
        const torch::Tensor z =
            centred.index_select(0, order.narrow(0, begin, size).to(state.device));
        state.denoiser_optimizer->zero_grad();
        // EDM reduces by summing over the code's entries and averaging over the batch.
        const torch::Tensor loss =
            denoising_loss(state, z, std::numeric_limits<double>::infinity()).sum(1).mean();
        const double value = loss.item<double>();
        check_finite(value, "stage I latent diffusion", "denoising", state.step, state.epoch);
        loss.backward();
        state.denoiser_optimizer->step();
        ++state.step;
        update_ema(state.denoiser_ema, state.denoiser, c.ema_decay, state.step);
        loss_sum += value * size;
        seen += size;
      }
    }
    ++state.epoch;
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (on_epoch) on_epoch(Phase::kDiffusion, state.epoch, loss_sum / seen, double(seen), seconds);
  }
  state.phase = Phase::kDone;
}

torch::Tensor denoising_loss(StageOneState& state, const torch::Tensor& z, double sigma_max) {
  if (state.config.diffusion.generator == Generator::kRectifiedFlow)
    return rectified_flow_loss(state.denoiser, z, state.generator,
                               rectified_flow_t_max(sigma_max, state.sigma_data));
  const EdmSchedule schedule = state.schedule();
  if (!std::isfinite(sigma_max)) return edm_loss(state.denoiser, z, schedule, state.generator);
  // ln sigma ~ N(p_mean, p_std^2) conditioned on sigma <= sigma_max, by the inverse CDF:
  // u ~ U(0, Phi(a)), a = (ln sigma_max - p_mean) / p_std, ln sigma = p_mean + p_std Phi^-1(u).
  const double a = (std::log(sigma_max) - schedule.p_mean) / schedule.p_std;
  const double cdf = 0.5 * std::erfc(-a / std::sqrt(2.0));
  const torch::Tensor u =
      (torch::rand({z.size(0)}, state.generator, torch::TensorOptions().dtype(torch::kDouble)) *
       cdf)
          .clamp_min(1e-300);
  const torch::Tensor normal = std::sqrt(2.0) * torch::erfinv(2.0 * u - 1.0);
  const torch::Tensor sigma =
      (schedule.p_mean + schedule.p_std * normal).exp().clamp_max(sigma_max).to(torch::kFloat);
  return edm_loss(state.denoiser, z, schedule, state.generator, sigma.to(z.device()));
}

torch::Tensor draw_codes(StageOneState& state, std::int64_t count, int steps,
                         at::Generator& generator) {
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

AutoencoderLoss autoencoder_loss(StageOneState& state, const torch::Tensor& batch) {
  const AutoencoderConfig& c = state.config.autoencoder;
  AutoencoderLoss terms;
  if (!c.variational) {
    terms.reconstruction =
        reconstruction_loss(state.autoencoder->forward(batch), batch, c.loss).mean();
    terms.kl = torch::zeros({}, batch.options());
    return terms;
  }
  auto [mean, logvar] = state.autoencoder->encode_distribution(batch);
  torch::Tensor z = mean;
  if (state.autoencoder->is_training()) {
    const torch::Tensor e =
        torch::randn(mean.sizes(), state.generator, mean.options().device(torch::kCPU))
            .to(mean.device());
    z = mean + (0.5 * logvar).exp() * e;
  }
  terms.reconstruction = reconstruction_loss(state.autoencoder->decode(z), batch, c.loss).mean();
  terms.kl = kl_divergence(mean, logvar).mean();
  return terms;
}

}  // namespace arapd::learn
