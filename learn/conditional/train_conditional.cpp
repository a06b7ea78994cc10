#include "learn/conditional/train_conditional.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <limits>
#include <optional>

#include <nlohmann/json.hpp>

#include "geometry/collection/shape_collection.h"
#include "geometry/core/error.h"
#include "geometry/core/file_lock.h"
#include "geometry/core/file_util.h"
#include "geometry/io/npy.h"
#include "learn/common/json_log.h"
#include "learn/common/optimizer_utils.h"
#include "learn/common/placement.h"
#include "learn/common/progress.h"
#include "learn/common/tensor_convert.h"
#include "learn/common/torch_threads.h"
#include "learn/conditional/conditional_run.h"
#include "learn/conditional/conditional_state.h"
#include "learn/conditional/views.h"
#include "learn/diffusion/denoising_loss.h"
#include "learn/stages/alternation.h"
#include "learn/stages/checkpoint.h"
#include "learn/stages/model.h"
#include "learn/stages/scoring.h"
#include "learn/stages/train.h"

namespace arapd::learn {
namespace fs = std::filesystem;
using geometry::InputError;

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// Codes drawn per sampler call when p_sync^c is drawn (bounds the memory of the tokens).
constexpr std::int64_t kDrawChunk = 512;

// The training views of every training shape, (N * views, P, 3) float on the CPU, and their
// directions (N * views, 3): row j * views + k is view k of training shape j.
struct ViewTable {
  torch::Tensor points, directions;
};

ViewTable make_training_views(const geometry::ShapeCollection& data,
                              const std::vector<std::int64_t>& train, const Config& config) {
  const ConditionalConfig& c = config.conditional;
  const std::int64_t N = static_cast<std::int64_t>(train.size()), V = c.views;
  ViewTable t;
  t.points = torch::empty({N * V, c.view_points, 3}, torch::kFloat);
  t.directions = torch::empty({N * V, 3}, torch::kDouble);
  std::vector<std::string> errors(static_cast<std::size_t>(N * V));
#pragma omp parallel for schedule(dynamic)
  for (std::int64_t r = 0; r < N * V; ++r) {
    const std::int64_t s = train[static_cast<std::size_t>(r / V)];
    try {
      const PartialView view =
          make_partial_view(data.shapes.shape(s).cast<double>(), data.template_mesh.F, s,
                            static_cast<int>(r % V), c, config.run.seed, ViewStream::kTraining);
      float* out = t.points[r].data_ptr<float>();
      for (std::int64_t i = 0; i < view.points.rows(); ++i)
        for (int a = 0; a < 3; ++a) out[3 * i + a] = static_cast<float>(view.points(i, a));
      for (int a = 0; a < 3; ++a) t.directions[r][a] = view.direction(a);
    } catch (const std::exception& e) {
      errors[static_cast<std::size_t>(r)] = e.what();
    }
  }
  for (std::int64_t r = 0; r < N * V; ++r)
    if (!errors[static_cast<std::size_t>(r)].empty())
      throw InputError("shape " + std::to_string(train[static_cast<std::size_t>(r / V)]) +
                       ", view " + std::to_string(r % V) + ": " +
                       errors[static_cast<std::size_t>(r)]);
  return t;
}

// One epoch's means for the log.
struct EpochMeasures {
  double loss = 0.0, synthetic_loss = 0.0;
  std::int64_t items = 0, synthetic_items = 0;
};

// One epoch of eq. Eq:DM:Loss3 (`synthetic`: with the weighted p_sync^c term of the round):
// diffusion.repeats passes over the N codes, each code with a random one of its shape's views.
EpochMeasures run_epoch(ConditionalState& s, const torch::Tensor& centred,
                        const torch::Tensor& views, bool synthetic) {
  const DiffusionConfig& dm = s.config.diffusion;
  const EdmSchedule schedule = s.schedule();
  const std::int64_t N = centred.size(0), V = s.config.conditional.views;
  const std::int64_t M = synthetic ? s.synthetic_codes.size(0) : 0;
  const std::int64_t steps_per_epoch = dm.repeats * ((N + dm.batch_size - 1) / dm.batch_size);
  const std::int64_t per_step = (M + steps_per_epoch - 1) / steps_per_epoch;
  const double mu = s.config.conditional.synthetic_weight;
  const double infinity = std::numeric_limits<double>::infinity();
  torch::Tensor synthetic_order, synthetic_centred, synthetic_weights;
  if (M > 0) {
    synthetic_order = torch::randperm(M, s.generator, torch::kLong);
    synthetic_centred = (s.synthetic_codes - s.latent_mean).to(s.device);
    synthetic_weights = s.synthetic_weights.to(s.device);
  }
  s.net->train();
  EpochMeasures m;
  std::int64_t step_in_epoch = 0;
  for (int pass = 0; pass < dm.repeats; ++pass) {
    const torch::Tensor order = torch::randperm(N, s.generator, torch::kLong);
    for (std::int64_t begin = 0; begin < N; begin += dm.batch_size, ++step_in_epoch) {
      const std::int64_t size = std::min<std::int64_t>(dm.batch_size, N - begin);
      const torch::Tensor picks = order.narrow(0, begin, size);
      const torch::Tensor view_rows =
          picks * V + torch::randint(V, {size}, s.generator, torch::kLong);
      s.optimizer->zero_grad();
      const torch::Tensor tokens = s.net->encode(views.index_select(0, view_rows).to(s.device));
      const torch::Tensor data_loss =
          bounded_edm_loss(s.net->denoiser, centred.index_select(0, picks.to(s.device)), schedule,
                           s.generator, infinity, tokens)
              .sum(1)
              .mean();
      const double data_value = data_loss.item<double>();
      check_finite(data_value, "conditional diffusion", "denoising (p_data)", s.step, s.epoch);
      torch::Tensor loss = data_loss;
      const std::int64_t from = step_in_epoch * per_step;
      if (M > 0 && from < M) {
        const torch::Tensor rows = synthetic_order.narrow(0, from, std::min(per_step, M - from));
        const torch::Tensor synthetic_tokens = s.net->encode(
            views.index_select(0, s.synthetic_views.index_select(0, rows)).to(s.device));
        const torch::Tensor rows_here = rows.to(s.device);
        const torch::Tensor weighted =
            (bounded_edm_loss(s.net->denoiser, synthetic_centred.index_select(0, rows_here),
                              schedule, s.generator, s.sigma_0, synthetic_tokens)
                 .sum(1) *
             synthetic_weights.index_select(0, rows_here))
                .mean();
        const double value = weighted.item<double>();
        check_finite(value, "conditional diffusion", "weighted denoising (p_sync^c)", s.step,
                     s.epoch);
        loss = loss + mu * weighted;
        m.synthetic_loss += value * rows.size(0);
        m.synthetic_items += rows.size(0);
      }
      loss.backward();
      s.optimizer->step();
      ++s.step;
      update_ema(*s.ema, *s.net, dm.ema_decay, s.step);
      m.loss += data_value * size;
      m.items += size;
    }
  }
  m.loss /= std::max<std::int64_t>(m.items, 1);
  if (m.synthetic_items > 0) m.synthetic_loss /= m.synthetic_items;
  return m;
}

// The options' config: the run's config.toml with the overrides (a new model) or the
// conditional folder's config.toml (resume), and the checks the conditional model needs.
Config conditional_config(const ConditionalTrainOptions& options, const ConditionalRunFolder& f) {
  if (options.resume) {
    if (!options.overrides.empty())
      throw InputError("--set is not allowed with --resume: the conditional model keeps '" +
                       f.config().string() + "'");
    if (!fs::is_regular_file(f.last()))
      throw InputError("--resume: '" + f.last().string() +
                       "' does not exist (no conditional model was started for this run; "
                       "leave out --resume)");
    return read_config(f.config().string());
  }
  for (const std::string& o : options.overrides)
    if (o.rfind("conditional.", 0) != 0)
      throw InputError("--set " + o +
                       ": only conditional.* fields can be set for --stage conditional (the "
                       "decoder and the run's latent space are fixed)");
  if (fs::exists(f.root()) && !fs::is_empty(f.root()))
    throw InputError("'" + f.root().string() +
                     "' already holds a conditional model; continue it with --resume, or "
                     "remove the folder to train a new one");
  const Config config = read_config(f.run_config().string(), options.overrides);
  if (config.autoencoder.architecture == AutoencoderArchitecture::kImplicit)
    throw InputError("--run '" + f.run.string() +
                     "': an implicit run; conditional generation is built for mesh runs so "
                     "far (issue 20: implicit runs once their Stages II/III exist)");
  if (config.diffusion.architecture != DenoiserArchitecture::kTransformer)
    throw InputError("--run '" + f.run.string() +
                     "': diffusion.architecture = \"mlp\" takes no condition tokens; the "
                     "conditional model needs the transformer denoiser");
  return config;
}

// RUN/conditional with its config, run.json, view directions and first checkpoint, built under
// a temporary name and renamed, so a failure leaves nothing behind.
void create_conditional_folder(const ConditionalRunFolder& f, const Config& config,
                               const std::vector<std::string>& overrides,
                               const BaseCheckpoint& base, const torch::Tensor& directions,
                               ConditionalState& state) {
  const fs::path staging = f.run / ".conditional.partial";
  fs::remove_all(staging);
  try {
    fs::create_directories(staging);
    auto at = [&](const fs::path& p) {
      return (staging / p.filename()).string();
    };
    geometry::write_file_atomically(at(f.config()), to_toml(config));
    char hash[17];
    std::snprintf(hash, sizeof hash, "%016llx", static_cast<unsigned long long>(base.hash));
    const nlohmann::json info = {{"base_checkpoint", base.name},
                                 {"base_bytes", base.bytes},
                                 {"base_fnv1a", hash},
                                 {"overrides", overrides}};
    geometry::write_file_atomically(at(f.info()), info.dump(2) + "\n");
    const torch::Tensor d = directions.contiguous();
    geometry::write_npy(at(f.directions()),
                        geometry::make_npy_array<double>({d.size(0), 3}, d.data_ptr<double>()));
    save_conditional(at(f.last()), state);
    if (fs::exists(f.root())) fs::remove(f.root());  // an empty folder (checked before)
    fs::rename(staging, f.root());
  } catch (...) {
    std::error_code ignored;
    fs::remove_all(staging, ignored);
    throw;
  }
}

}  // namespace

ConditionalTrainSummary train_conditional(const ConditionalTrainOptions& options) {
  const auto call_start = Clock::now();
  std::ostream& out = options.out ? *options.out : std::cout;
  const ConditionalRunFolder f(options.run_dir);
  const std::string base_path = TrainedModel::check_run(options.run_dir);
  Config config = conditional_config(options, f);
  const Config base_config = read_config(f.run_config().string());
  // The run's lock: no arapd-train may change the decoder while the conditional model trains.
  geometry::FileLock lock((f.run / ".lock").string(), "run folder '" + f.run.string() + "'");
  BaseCheckpoint base_id = options.resume ? read_base_checkpoint(f) : identify(base_path);
  if (options.resume) check_base_unchanged(f, base_id);

  const int threads = set_torch_threads(config.run.threads);
  const Placement placement = decide_placement(options.gpu_backend);
  const torch::Device& device = placement.network;
  RunState base = load_checkpoint(base_id.path, base_config, device);
  base.autoencoder->eval();
  const std::string data_dir = run_data_dir(f);
  const geometry::ShapeCollection data = geometry::read_shape_collection(data_dir);
  if (data.manifest.kind != geometry::CollectionKind::kMesh)
    throw InputError("data '" + data_dir + "' of run '" + f.run.string() +
                     "' is not a mesh collection");
  const std::int64_t N = static_cast<std::int64_t>(base.train_indices.size());
  if (N < 2)
    throw InputError("--run '" + f.run.string() + "': " + std::to_string(N) +
                     " training shape(s); the conditional model's scores need at least 2");
  const torch::Tensor shapes = to_tensor(data.shapes, base.train_indices, device);
  const ViewTable views = make_training_views(data, base.train_indices, config);
  std::unique_ptr<gpu::Backend> backend = make_kernel_backend(placement);
  const AlternationData alternation = make_alternation_data(base, shapes, *backend);

  ConditionalState s;
  if (options.resume) {
    s = load_conditional(f.last().string(), config, device);
  } else {
    const torch::Tensor flat = shapes.reshape({-1, 3}).to(torch::kCPU, torch::kDouble);
    s = make_conditional_state(config, base.latent_mean, base.sigma_data, std::get<0>(flat.min(0)),
                               std::get<0>(flat.max(0)), device);
    create_conditional_folder(f, config, options.overrides, base_id, views.directions, s);
  }
  out << placement.why << "; " << threads << " thread(s); " << N << " training codes of "
      << base_id.name << ".pt, " << config.conditional.views << " views of "
      << config.conditional.view_points << " points each\n";

  JsonLog log(f.log().string());
  ConditionalTrainSummary summary;
  int epochs_this_call = 0;
  auto save = [&](const char* why) {
    save_conditional(f.last().string(), s);
    summary.checkpoint = f.last().string();
    log.write({{"event", "checkpoint"},
               {"why", why},
               {"phase", s.phase == ConditionalPhase::kData     ? "data"
                         : s.phase == ConditionalPhase::kRounds ? "rounds"
                                                                : "finished"},
               {"round", s.round},
               {"epoch", s.epoch}});
  };
  auto after_epoch = [&](int total) {
    const int every = config.run.checkpoint_every;
    if (every > 0 && s.epoch % every == 0 && s.epoch < total) save("periodic");
    ++epochs_this_call;
    if (options.stop_after_epochs >= 0 && epochs_this_call >= options.stop_after_epochs)
      throw TrainingStopped("stopped after " + std::to_string(epochs_this_call) +
                            " epoch(s) as asked");
  };
  if (options.stop_after_epochs == 0)
    throw TrainingStopped("stopped before the first epoch as asked");

  const torch::Tensor centred = (base.codes - base.latent_mean).to(device);
  const ConditionalConfig& c = config.conditional;
  if (s.phase == ConditionalPhase::kData) {
    Progress progress("conditional (p_data)", c.epochs, s.epoch, "codes", out, options.terminal);
    while (s.epoch < c.epochs) {
      const auto start = Clock::now();
      const EpochMeasures m = run_epoch(s, centred, views.points, false);
      ++s.epoch;
      const double seconds = seconds_since(start);
      log.write({{"stage", "conditional"},
                 {"phase", "data"},
                 {"epoch", s.epoch},
                 {"step", s.step},
                 {"loss", m.loss},
                 {"codes_per_s", m.items / seconds},
                 {"seconds", seconds}});
      summary.loss = m.loss;
      summary.data_epochs = s.epoch;
      progress.update(s.epoch, m.loss, double(m.items), seconds);
      after_epoch(c.epochs);
    }
    progress.finish();
    // Stage III's eta and sigma_0 on the run's training codes (learn/stages/scoring.h).
    s.sigma_0 = sigma_zero(base.codes, config.scoring.sigma0_factor);
    s.eta = config.scoring.eta_factor *
            median(score_codes(base, alternation, base.codes, /*exclude_self=*/true));
    if (!(s.eta > 0))
      throw std::runtime_error("conditional rounds: the median r_deform of the training codes is " +
                               std::to_string(s.eta) + "; w(z) needs eta > 0");
    s.phase = ConditionalPhase::kRounds;
    s.epoch = 0;
    save("data phase done");
  }
  summary.data_epochs = c.epochs;
  const bool weighting = c.latent_weighting && c.synthetic_factor > 0;
  while (s.phase == ConditionalPhase::kRounds && s.round < c.rounds) {
    if (weighting && !s.synthetic_codes.defined()) {
      // p_sync^c: codes from the current conditional EMA model, each given a random training
      // view (paper: "the samples generated using the current conditional model").
      auto t0 = Clock::now();
      const std::int64_t M = c.synthetic_factor * N;
      const torch::Tensor rows = torch::randint(N * c.views, {M}, s.generator, torch::kLong);
      std::vector<torch::Tensor> drawn;
      for (std::int64_t b = 0; b < M; b += kDrawChunk)
        drawn.push_back(sample_conditional(
            s, s.ema, views.points.index_select(0, rows.narrow(0, b, std::min(kDrawChunk, M - b))),
            s.generator));
      const torch::Tensor codes = torch::cat(drawn, 0);
      const double sample_seconds = seconds_since(t0);
      t0 = Clock::now();
      const std::vector<float> scores = score_codes(base, alternation, codes, false);
      s.synthetic_codes = codes;
      s.synthetic_views = rows;
      s.synthetic_scores = torch::tensor(scores, torch::kFloat);
      s.synthetic_weights = score_weights(scores, s.eta);
      summary.mean_weight = s.synthetic_weights.mean().item<double>();
      log.write({{"event", "p_sync^c"},
                 {"round", s.round + 1},
                 {"codes", M},
                 {"mean_w", summary.mean_weight},
                 {"mean_r_deform", s.synthetic_scores.mean().item<double>()},
                 {"eta", s.eta},
                 {"sigma_0", s.sigma_0},
                 {"sample_seconds", sample_seconds},
                 {"score_seconds", seconds_since(t0)}});
      save("p_sync^c drawn");
    }
    Progress progress("conditional round " + std::to_string(s.round + 1), c.round_epochs, s.epoch,
                      "codes", out, options.terminal);
    while (s.epoch < c.round_epochs) {
      const auto start = Clock::now();
      const EpochMeasures m = run_epoch(s, centred, views.points, weighting);
      ++s.epoch;
      const double seconds = seconds_since(start);
      nlohmann::json line = {{"stage", "conditional"}, {"phase", "round"},
                             {"round", s.round + 1},   {"epoch", s.epoch},
                             {"step", s.step},         {"loss", m.loss},
                             {"seconds", seconds},     {"codes_per_s", m.items / seconds}};
      if (weighting) line["synthetic_loss"] = m.synthetic_loss;
      log.write(line);
      summary.loss = m.loss;
      summary.synthetic_loss = m.synthetic_loss;
      progress.update(s.epoch, m.loss, double(m.items + m.synthetic_items), seconds);
      after_epoch(c.round_epochs);
    }
    progress.finish();
    ++s.round;
    s.epoch = 0;
    s.synthetic_codes = s.synthetic_views = s.synthetic_weights = s.synthetic_scores =
        torch::Tensor();
    summary.rounds = s.round;
    save("round done");
  }
  summary.rounds = s.round;
  if (s.phase != ConditionalPhase::kFinished) {
    s.phase = ConditionalPhase::kFinished;
    save("finished");
  }
  geometry::write_file_atomically(f.final_checkpoint().string(),
                                  geometry::read_file_bytes(f.last().string()));
  summary.checkpoint = f.final_checkpoint().string();
  summary.seconds = seconds_since(call_start);
  log.write({{"event", "finished"}, {"rounds", s.round}, {"seconds", summary.seconds}});
  out << "conditional model: " << f.final_checkpoint().string() << " (" << s.round << " round(s); "
      << summary.seconds << " s this call)\n";
  return summary;
}

}  // namespace arapd::learn
