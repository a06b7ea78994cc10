#include "learn/stages/stage_one.h"

#include <ATen/CPUGeneratorImpl.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "learn/common/optimizer_utils.h"
#include "learn/diffusion/denoising_loss.h"
#include "learn/implicit/implicit_decoder.h"
#include "learn/mesh/arap_regularizer.h"

namespace arapd::learn {

namespace {

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// Step decay: lr_0 * decay^floor(epoch / every), a function of the epoch so a resumed run gets
// the same rate.
double autoencoder_learning_rate(const AutoencoderConfig& c, int epoch) {
  return c.lr * std::pow(c.lr_decay, epoch / c.lr_decay_every);
}

// The module Stage I trains: the mesh autoencoder or the implicit one.
torch::nn::Module& shape_model(RunState& state) {
  if (state.is_implicit()) return *state.implicit;
  return *state.autoencoder;
}

void set_sigma_data(EDMPrecond& net, double sigma_data) {
  torch::NoGradGuard no_grad;
  for (auto& item : net->named_buffers(/*recurse=*/false))
    if (item.key() == "sigma_data") item.value().fill_(sigma_data);
}

// The rest of a fresh state, after its shape model (`shape_parameters`, drawn from the seed
// already): the denoiser and its EMA (weights continue the same torch seed), both optimizers,
// the run's generator and empty codes.
void add_latent_model(RunState& state, std::vector<torch::Tensor> shape_parameters) {
  const Config& config = state.config;
  state.denoiser = make_denoiser(config, 0.5, state.device);
  state.denoiser_ema = make_denoiser(config, 0.5, state.device);
  copy_weights(state.denoiser_ema, state.denoiser);
  state.autoencoder_optimizer = make_adam(std::move(shape_parameters), config.autoencoder.lr,
                                          config.autoencoder.weight_decay);
  state.denoiser_optimizer = make_adam(state.denoiser->parameters(), config.diffusion.lr, 0.0);
  state.generator = at::make_generator<at::CPUGeneratorImpl>(config.run.seed);
  const int d = config.autoencoder.latent_dim;
  state.codes = torch::zeros({0, d});
  state.latent_mean = torch::zeros({d});
}

}  // namespace

void copy_weights(EDMPrecond& to, EDMPrecond& from) {
  torch::NoGradGuard no_grad;
  auto a = to->parameters();
  auto b = from->parameters();
  for (std::size_t i = 0; i < a.size(); ++i) a[i].copy_(b[i]);
  auto c = to->buffers();
  auto e = from->buffers();
  for (std::size_t i = 0; i < c.size(); ++i) c[i].copy_(e[i]);
}

EDMPrecond make_denoiser(const Config& config, double sigma_data, const torch::Device& device) {
  EDMPrecond net(LatentDenoiser(config.diffusion, config.autoencoder.latent_dim), sigma_data);
  net->to(device);
  return net;
}

RunState make_stage_one(const Config& config, const geometry::TriMesh& template_mesh,
                        const torch::Tensor& training_shapes,
                        std::vector<std::int64_t> train_indices, const torch::Device& device,
                        std::string* hierarchy_note) {
  RunState state;
  state.config = config;
  state.device = device;
  state.train_indices = std::move(train_indices);
  if (config.autoencoder.architecture == AutoencoderArchitecture::kChebyshev) {
    // Small templates allow fewer levels than a config asks for: the run keeps the levels that
    // can be built, and its config says so (the channels and pooling of those levels).
    AdaptedHierarchy adapted =
        build_mesh_hierarchy_adapted(template_mesh, config.autoencoder.pooling);
    state.hierarchy = std::move(adapted.hierarchy);
    const std::size_t levels = static_cast<std::size_t>(state.hierarchy.num_levels());
    if (levels < config.autoencoder.pooling.size()) {
      state.config.autoencoder.pooling.resize(levels);
      state.config.autoencoder.channels.resize(levels);
      if (hierarchy_note) *hierarchy_note = adapted.stopped;
    }
  } else {
    state.hierarchy = build_mesh_hierarchy(template_mesh, {});
  }
  const Config& used = state.config;
  // All weights are drawn here, from the seed, so a resumed run never re-draws any.
  torch::manual_seed(config.run.seed);
  auto [mean, std] = vertex_statistics(training_shapes.to(torch::kCPU));
  state.autoencoder = MeshAutoencoder(used.autoencoder, state.hierarchy, mean, std, device);
  add_latent_model(state, state.autoencoder->parameters());
  return state;
}

RunState make_stage_one_implicit(const Config& config, const torch::Tensor& training_points,
                                 std::vector<std::int64_t> train_indices,
                                 const torch::Device& device) {
  RunState state;
  state.config = config;
  state.device = device;
  state.train_indices = std::move(train_indices);
  torch::manual_seed(config.run.seed);
  auto [lo, hi] = padded_box(training_points, config.implicit.box_padding);
  state.implicit = ImplicitAutoencoder(config, lo, hi);
  state.implicit->to(device);
  add_latent_model(state, state.implicit->parameters());
  return state;
}

ImplicitLossTerms implicit_batch_loss(RunState& state, const torch::Tensor& points,
                                      const torch::Tensor& normals, const torch::Tensor& index) {
  const ImplicitConfig& im = state.config.implicit;
  const std::int64_t B = index.size(0), m = points.size(1);
  const auto cpu_float = torch::TensorOptions().dtype(torch::kFloat);
  const torch::Tensor lo = state.implicit->box_lo.to(state.device);
  const torch::Tensor extent = (state.implicit->box_hi - state.implicit->box_lo).to(state.device);
  const torch::Tensor clouds = points.index_select(0, index);
  // Every random draw from the run's generator (on the CPU), so a resumed run draws the same.
  const torch::Tensor picked =
      torch::randint(m, {B, im.surface_points}, state.generator, torch::kLong).to(state.device);
  const torch::Tensor surface = gather_points(clouds, picked);
  const torch::Tensor near =
      surface +
      im.near_sigma * torch::randn(surface.sizes(), state.generator, cpu_float).to(state.device);
  const torch::Tensor far =
      lo +
      extent * torch::rand({B, im.far_samples, 3}, state.generator, cpu_float).to(state.device);
  // The code: the encoder's, or for a VAE (SALD, GenCorres) a reparameterized draw from
  // q(z | P) with the KL term beside the data term.
  torch::Tensor z, kl;
  if (state.implicit->variational()) {
    auto [mean, logvar] = state.implicit->encode_distribution(clouds);
    const torch::Tensor e =
        torch::randn(mean.sizes(), state.generator, cpu_float).to(mean.device());
    z = state.implicit->is_training() ? mean + (0.5 * logvar).exp() * e : mean;
    kl = kl_divergence(mean, logvar).mean();
  } else {
    z = state.implicit->encode(clouds);
  }
  ImplicitLossTerms terms;
  if (im.loss == ImplicitLoss::kSald) {
    // SALD's term at the near and far samples, against the unsigned distance to the cloud.
    const torch::Tensor x = torch::cat({near, far}, 1).detach().requires_grad_(true);
    const torch::Tensor g = state.implicit->forward(x, z);
    auto [h, grad_h] = cloud_distance(x, clouds);
    terms = sald_loss(g, spatial_gradient(g, x), h, grad_h, im.sald_gradient_weight);
  } else {
    // One decoder pass over surface points and samples; the gradient in x feeds the eikonal and
    // normal terms (double backward).
    const torch::Tensor x = torch::cat({surface, near, far}, 1).detach().requires_grad_(true);
    const torch::Tensor g = state.implicit->forward(x, z);
    const torch::Tensor grad = spatial_gradient(g, x);
    const int P = im.surface_points;
    const torch::Tensor cloud_normals =
        normals.defined() ? normals.index_select(0, index) : torch::Tensor();
    terms = implicit_loss(
        g.narrow(1, 0, P), grad.narrow(1, 0, P),
        cloud_normals.defined() ? gather_points(cloud_normals, picked) : torch::Tensor(),
        grad.narrow(1, P, grad.size(1) - P),
        ImplicitLossWeights{im.surface_weight, im.eikonal_weight, im.normal_weight});
    // The near samples' squared distance to the tangent plane of their nearest cloud point
    // (cloud_plane_distance): what keeps two close surfaces apart.
    if (im.distance_weight > 0) {
      terms.distance =
          (g.narrow(1, P, P) - cloud_plane_distance(near, clouds, cloud_normals)).square().mean();
      terms.total = terms.total + im.distance_weight * terms.distance;
    }
  }
  if (kl.defined()) {
    terms.kl = kl;
    terms.total = terms.total + state.config.autoencoder.kl_weight * kl;
  }
  return terms;
}

ImplicitMeshOptions stage_mesh_options(const RunState& state) {
  ImplicitMeshOptions options;
  const torch::Tensor lo = state.implicit->box_lo.to(torch::kCPU, torch::kDouble);
  const torch::Tensor hi = state.implicit->box_hi.to(torch::kCPU, torch::kDouble);
  for (int a = 0; a < 3; ++a) {
    options.lo[a] = lo[a].item<double>();
    options.hi[a] = hi[a].item<double>();
  }
  options.grid.coarse = state.config.implicit.grid_coarse;
  options.grid.levels = state.config.implicit.stage_grid_levels;
  options.min_component_fraction = state.config.implicit.min_component_fraction;
  return options;
}

ImplicitRegularizerStep implicit_regularizer_step(RunState& state, gpu::Backend& backend,
                                                  const torch::Tensor& codes,
                                                  ImplicitRegularizerForm form, double weight,
                                                  const char* stage) {
  const RegularizerConfig& c = state.config.regularizer;
  const std::int64_t S = codes.size(0), d = codes.size(1);
  const std::int64_t k = c.directions == 0 ? d : c.directions;
  const ImplicitMeshOptions mesh_options = stage_mesh_options(state);
  ImplicitDecoder& decoder = state.implicit->decoder;
  const torch::Tensor cpu_codes = codes.to(torch::kCPU, torch::kFloat);
  ImplicitRegularizerStep step;
  double sum = 0.0;
  for (std::int64_t j = 0; j < S; ++j) {
    const torch::Tensor z = cpu_codes[j];
    torch::Tensor directions;
    if (c.directions == 0) {
      directions = torch::eye(d);
    } else {
      directions = torch::randn({d, k}, state.generator, torch::kFloat);
      directions = directions / directions.norm(2, /*dim=*/0, /*keepdim=*/true);
    }
    auto t0 = std::chrono::steady_clock::now();
    const ImplicitMesh mesh = mesh_implicit(decoder, z, backend, mesh_options);
    step.mesh_seconds += seconds_since(t0);
    t0 = std::chrono::steady_clock::now();
    const ImplicitRegularizer r = implicit_regularizer(
        decoder, mesh.mesh, z.to(state.device), directions, c.delta, weight / double(S), form);
    step.regularizer_seconds += seconds_since(t0);
    if (!r.ok) {
      ++step.skipped;
      continue;
    }
    check_finite(
        r.value, stage,
        form == ImplicitRegularizerForm::kArapReg ? "l_reg (GenCorres)" : "l_reg (normalized)",
        state.step, state.epoch);
    sum += r.value;
    ++step.solved;
  }
  if (step.solved > 0) step.mean = sum / step.solved;
  return step;
}

void train_implicit_autoencoder(RunState& state, const torch::Tensor& points,
                                const torch::Tensor& normals, const EpochCallback& on_epoch,
                                gpu::Backend* backend) {
  const AutoencoderConfig& c = state.config.autoencoder;
  const std::int64_t count = points.size(0);
  if (c.arap_weight > 0 && backend == nullptr)
    throw std::invalid_argument(
        "train_implicit_autoencoder: autoencoder.arap_weight > 0 meshes prior codes and needs a "
        "kernel backend");
  state.implicit->train();
  while (state.epoch < c.epochs) {
    const auto start = std::chrono::steady_clock::now();
    set_learning_rate(*state.autoencoder_optimizer, autoencoder_learning_rate(c, state.epoch));
    const torch::Tensor order = torch::randperm(count, state.generator, torch::kLong);
    double sums[6] = {0, 0, 0, 0, 0, 0};  // total, surface, eikonal, normal, kl, distance
    double reg_sum = 0.0;
    std::int64_t skipped = 0;
    for (std::int64_t begin = 0; begin < count; begin += c.batch_size) {
      const std::int64_t B = std::min<std::int64_t>(c.batch_size, count - begin);
      const torch::Tensor index = order.narrow(0, begin, B).to(state.device);
      state.autoencoder_optimizer->zero_grad();
      const ImplicitLossTerms terms = implicit_batch_loss(state, points, normals, index);
      const double value = terms.total.item<double>();
      check_finite(value, "stage I implicit autoencoder", "squared algebraic distance + IGR terms",
                   state.step, state.epoch);
      terms.total.backward();
      // GenCorres' term (autoencoder.arap_weight > 0) in the last arap_epochs epochs: its
      // gradient accumulates code by code into the decoder's.
      if (c.arap_weight > 0 && (c.arap_epochs == 0 || state.epoch >= c.epochs - c.arap_epochs)) {
        const torch::Tensor prior = torch::randn({c.arap_samples, c.latent_dim}, state.generator,
                                                 torch::TensorOptions().dtype(torch::kFloat));
        const ImplicitRegularizerStep r =
            implicit_regularizer_step(state, *backend, prior, ImplicitRegularizerForm::kArapReg,
                                      c.arap_weight, "stage I implicit autoencoder");
        reg_sum += r.mean * double(B);
        skipped += r.skipped;
      }
      state.autoencoder_optimizer->step();
      ++state.step;
      const double b = static_cast<double>(B);
      sums[0] += value * b;
      sums[1] += terms.surface.item<double>() * b;
      sums[2] += terms.eikonal.item<double>() * b;
      sums[3] += terms.normal.item<double>() * b;
      sums[4] += terms.kl.item<double>() * b;
      sums[5] += terms.distance.item<double>() * b;
    }
    ++state.epoch;
    state.epoch_kl = sums[4] / count;
    state.epoch_l_reg = reg_sum / count;
    state.epoch_skipped = skipped;
    state.epoch_surface = sums[1] / count;
    state.epoch_eikonal = sums[2] / count;
    state.epoch_normal = sums[3] / count;
    state.epoch_distance = sums[5] / count;
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (on_epoch)
      on_epoch(Phase::kAutoencoder, state.epoch, sums[0] / count, double(count), seconds);
  }
}

void train_autoencoder(RunState& state, const torch::Tensor& training_shapes,
                       const EpochCallback& on_epoch) {
  const AutoencoderConfig& c = state.config.autoencoder;
  const std::int64_t count = training_shapes.size(0);
  // ARAPReg's term (autoencoder.arap_weight > 0): l_reg on prior codes z ~ N(0, I) at every
  // step, throughout training (paper eq. Eq:ARAPReg:Training:Loss), or in the last
  // autoencoder.arap_epochs epochs.
  const bool arapreg = c.arap_weight > 0;
  torch::Tensor edges;
  if (arapreg) {
    const geometry::TriMesh& mesh = state.hierarchy.meshes.front();
    edges = directed_edges(geometry::adjacency(mesh.F, static_cast<geometry::Index>(mesh.V.rows())),
                           state.device);
  }
  state.autoencoder->train();
  while (state.epoch < c.epochs) {
    const auto start = std::chrono::steady_clock::now();
    set_learning_rate(*state.autoencoder_optimizer, autoencoder_learning_rate(c, state.epoch));
    // Seeded batching: a permutation per epoch from the run's generator.
    const torch::Tensor order = torch::randperm(count, state.generator, torch::kLong);
    double loss_sum = 0.0, reg_sum = 0.0;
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
      if (arapreg && (c.arap_epochs == 0 || state.epoch >= c.epochs - c.arap_epochs)) {
        const torch::Tensor prior = torch::randn({c.arap_samples, c.latent_dim}, state.generator,
                                                 torch::TensorOptions().dtype(torch::kFloat));
        const torch::Tensor l_reg =
            mean_latent_regularizer(state, edges, prior, state.config.regularizer.fd_step,
                                    LatentRegularizer::kArapReg, state.generator);
        const double reg = l_reg.item<double>();
        check_finite(reg, "stage I autoencoder", "l_reg (ARAPReg)", state.step, state.epoch);
        loss = loss + c.arap_weight * l_reg.to(torch::kFloat);
        reg_sum += reg * batch.size(0);
      }
      loss.backward();
      state.autoencoder_optimizer->step();
      ++state.step;
      loss_sum += value * batch.size(0);
    }
    ++state.epoch;
    state.epoch_l_reg = reg_sum / count;
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (on_epoch)
      on_epoch(Phase::kAutoencoder, state.epoch, loss_sum / count, double(count), seconds);
  }
}

torch::Tensor encode_shapes(RunState& state, const torch::Tensor& shapes) {
  torch::NoGradGuard no_grad;
  std::vector<torch::Tensor> parts;
  const std::int64_t count = shapes.size(0);
  const std::int64_t batch = std::max(1, state.config.autoencoder.batch_size);
  for (std::int64_t begin = 0; begin < count; begin += batch) {
    const torch::Tensor part = shapes.narrow(0, begin, std::min(batch, count - begin));
    parts.push_back(state.is_implicit() ? state.implicit->encode(part)
                                        : state.autoencoder->encode(part));
  }
  return torch::cat(parts).to(torch::kCPU, torch::kFloat);
}

void encode_training_set(RunState& state, const torch::Tensor& training_shapes) {
  torch::NoGradGuard no_grad;
  shape_model(state).eval();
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
  shape_model(state).train();
  state.phase = Phase::kDiffusion;
  state.epoch = 0;
  state.step = 0;
}

void train_diffusion(RunState& state, const EpochCallback& on_epoch) {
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
        update_ema(*state.denoiser_ema, *state.denoiser, c.ema_decay, state.step);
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

AutoencoderLoss autoencoder_loss(RunState& state, const torch::Tensor& batch) {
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

torch::Tensor mean_latent_regularizer(RunState& state, const torch::Tensor& edges,
                                      const torch::Tensor& codes, double h, LatentRegularizer form,
                                      at::Generator& generator) {
  const RegularizerConfig& c = state.config.regularizer;
  const std::int64_t B = codes.size(0), d = codes.size(1);
  const std::int64_t k = c.directions == 0 ? d : c.directions;
  // Directions (B, k, d): the identity, or k random unit vectors per code.
  torch::Tensor U;
  if (c.directions == 0) {
    U = torch::eye(d).unsqueeze(0).expand({B, d, d});
  } else {
    U = torch::randn({B, k, d}, generator, torch::TensorOptions().dtype(torch::kFloat));
    U = U / U.norm(2, /*dim=*/2, /*keepdim=*/true);
  }
  const torch::Tensor z = codes.to(torch::kCPU, torch::kFloat).unsqueeze(1);  // (B, 1, d)
  const torch::Tensor all = torch::cat({z, z + h * U}, 1).reshape({B * (k + 1), d});
  const torch::Tensor shapes =
      state.autoencoder->decode(all.to(state.device)).view({B, k + 1, -1, 3});
  torch::Tensor total = torch::zeros({}, torch::TensorOptions().dtype(torch::kDouble));
  total = total.to(state.device);
  for (std::int64_t b = 0; b < B; ++b) {
    const torch::Tensor p = shapes[b][0];
    const torch::Tensor J = ((shapes[b].narrow(0, 1, k) - p) / h).reshape({k, -1}).t();
    if (form == LatentRegularizer::kArapReg) {
      total = total + arapreg_regularizer(p, J, edges);
      continue;
    }
    // delta relative to the mean squared column norm of J, so it means the same in any units.
    const double scale = J.detach().square().sum().item<double>() / static_cast<double>(k);
    total = total + normalized_arap_regularizer(p, J, edges, c.delta * std::max(scale, 1e-30));
  }
  return total / static_cast<double>(B);
}

}  // namespace arapd::learn
