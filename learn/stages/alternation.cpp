#include "learn/stages/alternation.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "learn/common/optimizer_utils.h"
#include "learn/diffusion/denoising_loss.h"
#include "learn/diffusion/draw_codes.h"
#include "learn/implicit/implicit_regularizer.h"
#include "learn/implicit/implicit_scoring.h"
#include "learn/mesh/arap_regularizer.h"
#include "learn/stages/scoring.h"
#include "learn/stages/stage_one.h"

namespace arapd::learn {
namespace {

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

torch::Tensor decode_batches(RunState& state, const torch::Tensor& codes) {
  torch::NoGradGuard no_grad;
  std::vector<torch::Tensor> parts;
  const std::int64_t count = codes.size(0), batch = 64;
  for (std::int64_t begin = 0; begin < count; begin += batch)
    parts.push_back(state.autoencoder
                        ->decode(codes.narrow(0, begin, std::min(batch, count - begin))
                                     .to(state.device, torch::kFloat))
                        .to(torch::kCPU));
  if (parts.empty()) return torch::zeros({0, state.hierarchy.num_vertices(0), 3});
  return torch::cat(parts);
}

}  // namespace

torch::Tensor decode_codes(RunState& state, const torch::Tensor& codes) {
  const bool was_training = state.autoencoder->is_training();
  state.autoencoder->eval();
  torch::Tensor shapes = decode_batches(state, codes);
  if (was_training) state.autoencoder->train();
  return shapes;
}

AlternationData make_alternation_data(const RunState& state, const torch::Tensor& training_shapes,
                                      gpu::Backend& backend,
                                      const torch::Tensor& training_normals) {
  AlternationData data;
  data.training_shapes = training_shapes;
  data.backend = &backend;
  if (state.is_implicit()) {
    data.training_normals = training_normals;
    return data;
  }
  const geometry::TriMesh& mesh = state.hierarchy.meshes.front();
  data.adjacency = geometry::adjacency(mesh.F, static_cast<geometry::Index>(mesh.V.rows()));
  data.edges = directed_edges(data.adjacency, state.device);
  data.backend = &backend;
  return data;
}

namespace {

// Stage II of an implicit run (see train_decoder_stage).
void train_implicit_decoder_stage(RunState& state, const AlternationData& data,
                                  const AlternationCallback& on_epoch) {
  const AutoencoderConfig& ae = state.config.autoencoder;
  const RegularizerConfig& c = state.config.regularizer;
  const bool regularized = state.config.stages.decoder_regularizer;
  const std::int64_t count = data.training_shapes.size(0);
  set_learning_rate(*state.autoencoder_optimizer, c.lr);
  while (state.epoch < state.config.stages.autoencoder_epochs) {
    const auto start = std::chrono::steady_clock::now();
    const torch::Tensor pool =
        regularized ? draw_codes(state, c.samples_per_epoch, c.sampler_steps, state.generator)
                    : torch::Tensor();
    state.implicit->train();
    const torch::Tensor order = torch::randperm(count, state.generator, torch::kLong);
    RoundMeasures m;
    std::int64_t weighted = 0;  // shapes of the steps with at least one solved code
    for (std::int64_t begin = 0; begin < count; begin += ae.batch_size) {
      const std::int64_t size = std::min<std::int64_t>(ae.batch_size, count - begin);
      const torch::Tensor index = order.narrow(0, begin, size).to(state.device);
      state.autoencoder_optimizer->zero_grad();
      const ImplicitLossTerms terms =
          implicit_batch_loss(state, data.training_shapes, data.training_normals, index);
      const double recon = terms.total.item<double>();
      check_finite(recon, "stage II implicit decoder", "squared algebraic distance + IGR terms",
                   state.step, state.epoch);
      terms.total.backward();
      if (regularized) {
        const torch::Tensor picks =
            torch::randint(pool.size(0), {c.samples_per_step}, state.generator, torch::kLong);
        const ImplicitRegularizerStep r = implicit_regularizer_step(
            state, *data.backend, pool.index_select(0, picks), ImplicitRegularizerForm::kNormalized,
            c.weight, "stage II implicit decoder");
        m.mesh_seconds += r.mesh_seconds;
        m.regularizer_seconds += r.regularizer_seconds;
        m.skipped += r.skipped;
        if (r.solved > 0) {
          m.l_reg += r.mean * size;
          weighted += size;
        }
      }
      state.autoencoder_optimizer->step();
      ++state.step;
      m.reconstruction += recon * size;
    }
    m.reconstruction /= count;
    if (weighted > 0) m.l_reg /= weighted;
    ++state.epoch;
    if (on_epoch) on_epoch(Phase::kDecoder, state.epoch, m, double(count), seconds_since(start));
  }
}

// Meshes of every training code under the current decoder, once per Stage III.
void ensure_training_meshes(RunState& state, const AlternationData& data, double* mesh_seconds) {
  if (static_cast<std::int64_t>(data.training_meshes.size()) == state.codes.size(0)) return;
  const auto t0 = std::chrono::steady_clock::now();
  const ImplicitMeshOptions options = stage_mesh_options(state);
  data.training_meshes.clear();
  for (std::int64_t i = 0; i < state.codes.size(0); ++i)
    data.training_meshes.push_back(
        mesh_implicit(state.implicit->decoder, state.codes[i], *data.backend, options));
  if (mesh_seconds) *mesh_seconds += seconds_since(t0);
}

std::vector<float> score_implicit_codes(RunState& state, const AlternationData& data,
                                        const torch::Tensor& codes, bool exclude_self,
                                        std::int64_t* gated, double* mesh_seconds) {
  ensure_training_meshes(state, data, mesh_seconds);
  const ScoringConfig& sc = state.config.scoring;
  const auto closest = latent_neighbours(codes, state.codes, sc.r_deform.top_k, exclude_self);
  const ImplicitMeshOptions options = stage_mesh_options(state);
  const torch::Tensor cpu_codes = codes.to(torch::kCPU, torch::kFloat);
  std::vector<float> scores(static_cast<std::size_t>(codes.size(0)));
  for (std::int64_t b = 0; b < codes.size(0); ++b) {
    const auto t0 = std::chrono::steady_clock::now();
    ImplicitMesh own;
    if (!exclude_self)
      own = mesh_implicit(state.implicit->decoder, cpu_codes[b], *data.backend, options);
    if (mesh_seconds) *mesh_seconds += seconds_since(t0);
    const ImplicitMesh& target = exclude_self ? data.training_meshes[std::size_t(b)] : own;
    // The mean over the top_k closest training shapes (1: the paper's closest shape).
    double sum = 0.0;
    for (const geometry::Index i : closest[std::size_t(b)])
      sum += gated_implicit_score(*data.backend, state.implicit->decoder,
                                  data.training_meshes[std::size_t(i)], state.codes[i], target,
                                  cpu_codes[b], sc.r_deform, state.config.implicit.deform_steps);
    const double score = sum / double(closest[std::size_t(b)].size());
    if (!std::isfinite(score) && gated) ++*gated;
    scores[std::size_t(b)] = static_cast<float>(score);
  }
  return scores;
}

// The mean of the finite scores (a gated code's is +infinity); 0 when none is.
double mean_finite(const std::vector<float>& scores) {
  double sum = 0.0;
  std::int64_t count = 0;
  for (const float s : scores)
    if (std::isfinite(s)) {
      sum += s;
      ++count;
    }
  return count > 0 ? sum / double(count) : 0.0;
}

}  // namespace

torch::Tensor mean_regularizer(RunState& state, const AlternationData& data,
                               const torch::Tensor& codes, at::Generator& generator) {
  return mean_latent_regularizer(state, data.edges, codes,
                                 state.config.regularizer.fd_step * state.sigma_data,
                                 LatentRegularizer::kNormalized, generator);
}

void train_decoder_stage(RunState& state, const AlternationData& data,
                         const AlternationCallback& on_epoch) {
  if (state.is_implicit()) {
    train_implicit_decoder_stage(state, data, on_epoch);
    return;
  }
  const AutoencoderConfig& ae = state.config.autoencoder;
  const RegularizerConfig& c = state.config.regularizer;
  const bool regularized = state.config.stages.decoder_regularizer;
  const std::int64_t count = data.training_shapes.size(0);
  set_learning_rate(*state.autoencoder_optimizer, c.lr);
  while (state.epoch < state.config.stages.autoencoder_epochs) {
    const auto start = std::chrono::steady_clock::now();
    // p_sync of this epoch, from the current (EMA) latent model (none for NoDeReg).
    const torch::Tensor pool =
        regularized ? draw_codes(state, c.samples_per_epoch, c.sampler_steps, state.generator)
                    : torch::Tensor();
    state.autoencoder->train();
    const torch::Tensor order = torch::randperm(count, state.generator, torch::kLong);
    RoundMeasures m;
    for (std::int64_t begin = 0; begin < count; begin += ae.batch_size) {
      const std::int64_t size = std::min<std::int64_t>(ae.batch_size, count - begin);
      const torch::Tensor batch =
          data.training_shapes.index_select(0, order.narrow(0, begin, size).to(state.device));
      state.autoencoder_optimizer->zero_grad();
      const AutoencoderLoss terms = autoencoder_loss(state, batch);
      const double recon = terms.reconstruction.item<double>();
      check_finite(recon, "stage II decoder", "reconstruction", state.step, state.epoch);
      torch::Tensor loss = terms.reconstruction;
      double reg = 0.0;
      if (regularized) {
        const torch::Tensor picks =
            torch::randint(pool.size(0), {c.samples_per_step}, state.generator, torch::kLong);
        const torch::Tensor l_reg =
            mean_regularizer(state, data, pool.index_select(0, picks), state.generator);
        reg = l_reg.item<double>();
        check_finite(reg, "stage II decoder", "l_reg (normalized ARAP)", state.step, state.epoch);
        loss = loss + c.weight * l_reg.to(torch::kFloat);
      }
      if (ae.variational) loss = loss + ae.kl_weight * terms.kl;
      loss.backward();
      state.autoencoder_optimizer->step();
      ++state.step;
      m.reconstruction += recon * size;
      m.l_reg += reg * size;
    }
    m.reconstruction /= count;
    m.l_reg /= count;
    ++state.epoch;
    if (on_epoch) on_epoch(Phase::kDecoder, state.epoch, m, double(count), seconds_since(start));
  }
}

std::vector<float> score_codes(RunState& state, const AlternationData& data,
                               const torch::Tensor& codes, bool exclude_self, std::int64_t* gated,
                               double* mesh_seconds) {
  if (state.is_implicit())
    return score_implicit_codes(state, data, codes, exclude_self, gated, mesh_seconds);
  const torch::Tensor shapes = decode_codes(state, codes);
  const auto closest =
      latent_neighbours(codes, state.codes, state.config.scoring.r_deform.top_k, exclude_self);
  return deformation_scores(*data.backend, shapes, data.training_shapes, closest, data.adjacency,
                            state.config.scoring.r_deform);
}

void begin_latent_stage(RunState& state, const AlternationData& data) {
  if (state.is_implicit()) {
    state.implicit->eval();
    data.training_meshes.clear();  // Stage II moved the decoder
  } else {
    state.autoencoder->eval();
  }
  state.codes = encode_shapes(state, data.training_shapes);
  state.sigma_0 = sigma_zero(state.codes, state.config.scoring.sigma0_factor);
  state.phase = Phase::kLatent;
  state.epoch = 0;
  // stages.ema = "restart" (issue 16 item 4): the sampled EMA starts the stage as the live
  // denoiser, so p_sync and the stage's result are this stage's model, not mostly Stage I's.
  if (state.config.stages.ema == EmaPolicy::kRestart)
    copy_weights(state.denoiser_ema, state.denoiser);
  if (state.is_implicit()) {
    // NoLaReg needs no eta (an implicit score costs a deformation path). eta is the median over
    // the training codes the genus gate passes; when none does (an undertrained decoder),
    // eta = 0 and the round's Stage III trains on p_data alone (train_latent_stage).
    state.eta = 0.0;
    if (!state.config.stages.latent_weighting) return;
    std::vector<float> scores = score_codes(state, data, state.codes, /*exclude_self=*/true);
    scores.erase(
        std::remove_if(scores.begin(), scores.end(), [](float s) { return !std::isfinite(s); }),
        scores.end());
    if (!scores.empty()) state.eta = state.config.scoring.eta_factor * median(scores);
    return;
  }
  const std::vector<float> scores = score_codes(state, data, state.codes, /*exclude_self=*/true);
  state.eta = state.config.scoring.eta_factor * median(scores);
  if (!(state.eta > 0))
    throw std::runtime_error("stage III: the median r_deform of the training codes is " +
                             std::to_string(state.eta) +
                             "; the weights w(z) need eta > 0 (identical training shapes?)");
}

double latent_stage_ema_decay(const Config& config, std::int64_t training_codes) {
  const DiffusionConfig& dm = config.diffusion;
  if (config.stages.ema == EmaPolicy::kCarry) return dm.ema_decay;
  const std::int64_t steps = std::int64_t(config.stages.diffusion_epochs) * dm.repeats *
                             ((training_codes + dm.batch_size - 1) / dm.batch_size);
  return std::min(dm.ema_decay, 1.0 - 10.0 / std::max<std::int64_t>(steps, 20));
}

void train_latent_stage(RunState& state, const AlternationData& data,
                        const AlternationCallback& on_epoch) {
  const DiffusionConfig& dm = state.config.diffusion;
  const ScoringConfig& sc = state.config.scoring;
  // An implicit round whose training codes all failed the genus gate has eta = 0: no weights.
  const bool weighting = state.config.stages.latent_weighting && state.eta > 0;
  const torch::Tensor centred = (state.codes - state.latent_mean).to(state.device);
  const std::int64_t N = centred.size(0);
  const std::int64_t M = weighting ? sc.synthetic_factor * N : 0;
  const std::int64_t steps_per_epoch = dm.repeats * ((N + dm.batch_size - 1) / dm.batch_size);
  const std::int64_t per_step = (M + steps_per_epoch - 1) / steps_per_epoch;
  const double ema_decay = latent_stage_ema_decay(state.config, N);
  set_learning_rate(*state.denoiser_optimizer, dm.lr);
  while (state.epoch < state.config.stages.diffusion_epochs) {
    const auto start = std::chrono::steady_clock::now();
    RoundMeasures m;
    torch::Tensor synthetic, weights;
    if (M > 0) {
      // This epoch's p_sync codes, scored and weighted (eq. Eq:DM:Loss2's second term).
      auto t0 = std::chrono::steady_clock::now();
      state.synthetic_codes = draw_codes(state, M, sc.sampler_steps, state.generator);
      m.sample_seconds = seconds_since(t0);
      t0 = std::chrono::steady_clock::now();
      const std::vector<float> scores =
          score_codes(state, data, state.synthetic_codes, false, &m.gated, &m.mesh_seconds);
      m.score_seconds = seconds_since(t0);
      m.scored = M;
      state.synthetic_scores = torch::tensor(scores, torch::kFloat);
      state.synthetic_weights = score_weights(scores, state.eta);
      synthetic = (state.synthetic_codes - state.latent_mean).to(state.device);
      weights = state.synthetic_weights.to(state.device);
      m.mean_weight = state.synthetic_weights.mean().item<double>();
      m.mean_score = mean_finite(scores);
    }
    const torch::Tensor synthetic_order =
        M > 0 ? torch::randperm(M, state.generator, torch::kLong) : torch::Tensor();
    state.denoiser->train();
    std::int64_t seen = 0, used = 0, step_in_epoch = 0;
    for (int pass = 0; pass < dm.repeats; ++pass) {
      const torch::Tensor order = torch::randperm(N, state.generator, torch::kLong);
      for (std::int64_t begin = 0; begin < N; begin += dm.batch_size, ++step_in_epoch) {
        const std::int64_t size = std::min<std::int64_t>(dm.batch_size, N - begin);
        const torch::Tensor z =
            centred.index_select(0, order.narrow(0, begin, size).to(state.device));
        state.denoiser_optimizer->zero_grad();
        const torch::Tensor data_loss =
            denoising_loss(state, z, std::numeric_limits<double>::infinity()).sum(1).mean();
        const double data_value = data_loss.item<double>();
        check_finite(data_value, "stage III latent diffusion", "denoising (p_data)", state.step,
                     state.epoch);
        torch::Tensor loss = data_loss;
        const std::int64_t from = step_in_epoch * per_step;
        if (M > 0 && from < M) {
          const torch::Tensor picks =
              synthetic_order.narrow(0, from, std::min(per_step, M - from)).to(state.device);
          const torch::Tensor w = weights.index_select(0, picks);
          const torch::Tensor synthetic_loss =
              (denoising_loss(state, synthetic.index_select(0, picks), state.sigma_0).sum(1) * w)
                  .mean();
          const double value = synthetic_loss.item<double>();
          check_finite(value, "stage III latent diffusion", "weighted denoising (p_sync)",
                       state.step, state.epoch);
          loss = loss + sc.synthetic_weight * synthetic_loss;
          m.synthetic_loss += value * picks.size(0);
          used += picks.size(0);
        }
        loss.backward();
        state.denoiser_optimizer->step();
        ++state.step;
        update_ema(*state.denoiser_ema, *state.denoiser, ema_decay, state.step);
        m.data_loss += data_value * size;
        seen += size;
      }
    }
    m.data_loss /= std::max<std::int64_t>(seen, 1);
    if (used > 0) m.synthetic_loss /= used;
    ++state.epoch;
    if (on_epoch)
      on_epoch(Phase::kLatent, state.epoch, m, double(seen + used), seconds_since(start));
  }
}

}  // namespace arapd::learn
