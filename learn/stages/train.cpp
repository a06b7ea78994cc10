#include "learn/stages/train.h"

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <sstream>
#include <string>

#include <ATen/CPUGeneratorImpl.h>
#include <nlohmann/json.hpp>

#include "geometry/body/body_family.h"
#include "geometry/collection/shape_collection.h"
#include "geometry/core/error.h"
#include "geometry/core/file_lock.h"
#include "geometry/core/file_util.h"
#include "gpu/backend.h"
#include "learn/common/json_log.h"
#include "learn/common/placement.h"
#include "learn/common/progress.h"
#include "learn/common/tensor_convert.h"
#include "learn/common/torch_threads.h"
#include "learn/common/variant.h"
#include "learn/diffusion/draw_codes.h"
#include "learn/evaluation/evaluate.h"
#include "learn/evaluation/metrics.h"
#include "learn/stages/alternation.h"
#include "learn/stages/checkpoint.h"
#include "learn/stages/stage_one.h"

namespace arapd::learn {
namespace fs = std::filesystem;
namespace {

using geometry::InputError;

std::string read_text(const fs::path& path) {
  return geometry::read_file_bytes(path.string());
}

void write_text(const fs::path& path, const std::string& text) {
  geometry::write_file_atomically(path.string(), text);
}

// run.json as an object; a file that is not JSON is an InputError naming it.
nlohmann::json read_run_info(const fs::path& path) {
  try {
    return nlohmann::json::parse(read_text(path));
  } catch (const nlohmann::json::exception& e) {
    throw InputError("'" + path.string() + "' is not valid JSON (" + e.what() + ")");
  }
}

struct RunFolder {
  fs::path root;
  fs::path config() const { return root / "config.toml"; }
  fs::path info() const { return root / "run.json"; }
  fs::path log() const { return root / "log.jsonl"; }
  fs::path checkpoints() const { return root / "checkpoints"; }
  fs::path last() const { return checkpoints() / "last.pt"; }
  fs::path stage1() const { return checkpoints() / "stage1.pt"; }
  fs::path final_checkpoint() const { return checkpoints() / "final.pt"; }
  // Held (flock) by the arapd-train process working on the run, for its whole life: a second
  // process on the same folder is refused, naming the holder's PID.
  fs::path lock() const { return root / ".lock"; }
};

// Temporary files of writes a killed process never finished (geometry::write_file_atomically
// names them ".<name>.tmp<pid>_<n><ext>"); called with the run's lock held, so none is in use.
void remove_stale_temporaries(const RunFolder& run) {
  for (const fs::path& folder : {run.root, run.checkpoints()}) {
    std::error_code ec;
    for (const auto& entry : fs::directory_iterator(folder, ec)) {
      const std::string name = entry.path().filename().string();
      if (name.size() > 1 && name[0] == '.' && name.find(".tmp") != std::string::npos &&
          entry.is_regular_file(ec))
        fs::remove(entry.path(), ec);
    }
  }
}

// The refusal of a fresh run into a folder that is not empty, naming the process that trains it
// when one does.
InputError occupied(const RunFolder& run) {
  const long pid = geometry::FileLock::holder(run.lock().string());
  if (pid >= 0)
    return InputError("--out: '" + run.root.string() + "' is being trained by process " +
                      (pid > 0 ? std::to_string(pid) : std::string("(unknown PID)")) +
                      "; wait for it, or pick another folder");
  return InputError("--out: '" + run.root.string() +
                    "' exists and is not empty; use --resume to continue it or pick another "
                    "folder");
}

// The training shapes of a mesh collection as (S_train, n, 3) on `device`.
torch::Tensor training_shapes(const geometry::ShapeCollection& data, const torch::Device& device) {
  return to_tensor(data.shapes, data.split.train, device);
}

// The dataset for a run: its kind must be the one the config's autoencoder trains on (mesh
// architectures: kind "mesh"; "implicit": kind "points"), else an InputError naming both.
geometry::ShapeCollection read_training_collection(const std::string& dir, const Config& config,
                                                   const std::string& config_source) {
  geometry::ShapeCollection data = geometry::read_shape_collection(dir);
  const bool implicit = config.autoencoder.architecture == AutoencoderArchitecture::kImplicit;
  const bool points = data.manifest.kind == geometry::CollectionKind::kPoints;
  if (implicit && !points)
    throw InputError("data '" + dir + "': manifest.json kind is \"mesh\", but config '" +
                     config_source +
                     "' has autoencoder.architecture = \"implicit\", which trains on point "
                     "clouds (kind \"points\"); sample them with arapd-data points --in " +
                     dir + " --out " + dir + "-points, or train a mesh config (configs/demo.toml)");
  if (!implicit && points)
    throw InputError("data '" + dir + "': manifest.json kind is \"points\", but config '" +
                     config_source +
                     "' trains the mesh autoencoder, which needs kind \"mesh\" (shapes sharing "
                     "template.ply's connectivity); train point clouds with an implicit config "
                     "(configs/implicit-demo.toml)");
  if (data.split.train.empty())
    throw InputError("data '" + dir + "': split.json has no training shapes");
  return data;
}

// The paper's convergence measures after a round (stages.eval_samples / eval_fits): d_W of
// sampled shapes against the training shapes and e_t of the first fits, in data units; null
// (NaN in JSON terms: absent) when not measured. Codes come from a generator seeded by the run's
// seed and the round, so the estimates never change the training's random stream.
struct RoundEstimates {
  nlohmann::json d_w, e_t;  // numbers, or null when not measured
  std::int64_t samples = 0, fits = 0;
  double seconds = 0.0;
};

RoundEstimates estimate_round(RunState& state, const torch::Tensor& training,
                              const geometry::ShapeCollection& data, const std::string& data_dir,
                              gpu::Backend& backend) {
  RoundEstimates r;
  const StagesConfig& st = state.config.stages;
  // An implicit run's rounds are measured by arapd-eval --checkpoint round_NN (its samples must
  // be meshed and area-sampled first, learn/evaluation/evaluate.h).
  if (st.eval_samples <= 0 || state.is_implicit()) return r;
  const auto start = std::chrono::steady_clock::now();
  at::Generator generator =
      at::make_generator<at::CPUGeneratorImpl>(state.config.run.seed * 1000003 + state.round);
  const torch::Tensor codes = draw_codes(state, st.eval_samples, 0, generator);
  const torch::Tensor shapes = decode_codes(state, codes).contiguous();
  const torch::Tensor reference = training.to(torch::kCPU, torch::kFloat).contiguous();
  const std::int64_t n = shapes.size(1);
  const geometry::ShapeStackView generated{shapes.data_ptr<float>(), shapes.size(0), n};
  const WassersteinResult w =
      wasserstein_distance(backend, generated, {reference.data_ptr<float>(), reference.size(0), n});
  r.d_w = w.distance;
  r.samples = shapes.size(0);
  if (st.eval_fits > 0 && data.params.rows() > 0) {
    try {
      const geometry::BodyModel model = geometry::read_body_model(data_dir);
      std::vector<geometry::MatrixX3d> fitted;
      std::vector<Eigen::VectorXd> init;
      for (std::int64_t s = 0; s < std::min<std::int64_t>(st.eval_fits, shapes.size(0)); ++s) {
        fitted.push_back(to_matrix(shapes, s));
        const std::int64_t shape_index = state.train_indices[w.closest[s]];
        init.push_back(data.params.row(shape_index).transpose().cast<double>());
      }
      // The fit of arapd-eval's e_t (EvaluateOptions' default lambda), so the estimates and the
      // evaluation measure the same thing.
      const std::vector<double> errors =
          template_fit_errors(backend, model, fitted, init, EvaluateOptions{}.fit);
      double sum = 0.0;
      for (double e : errors) sum += e;
      r.e_t = sum / static_cast<double>(errors.size());
      r.fits = static_cast<std::int64_t>(errors.size());
    } catch (const InputError&) {
      // No body model in the data folder (an imported collection): e_t stays unmeasured.
    }
  }
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return r;
}

// What train() checks before anything is created: the run folder, the config (and the text its
// RUN/config.toml gets), the data folder and the stage.
struct OpenedRun {
  RunFolder run;
  std::optional<geometry::FileLock> lock;  // of a resumed run from the start; of a new one from
                                           // create_run_folder on
  Config config;
  std::string config_text;
  std::string data_dir;
  std::string hierarchy_note;  // why a new run has fewer pooling levels than its config asked
  Stage stage = Stage::kI;
};

OpenedRun open_run(const TrainOptions& options) {
  if (options.run_dir.empty()) throw InputError("--out: the run folder is required");
  fs::path root = fs::path(options.run_dir).lexically_normal();
  if (root.filename().empty()) root = root.parent_path();  // "runs/x/" -> "runs/x"
  OpenedRun r;
  r.run = RunFolder{root};
  const RunFolder& run = r.run;
  r.data_dir = options.data_dir;
  r.stage = options.stage == Stage::kDefault ? Stage::kI : options.stage;
  if (options.resume) {
    if (!fs::is_regular_file(run.config()) || !fs::is_regular_file(run.last()))
      throw InputError("--resume: '" + run.root.string() +
                       "' is not a run folder with a checkpoint (expected config.toml and "
                       "checkpoints/last.pt)");
    r.lock.emplace(run.lock().string(), "run folder '" + run.root.string() + "'");
    remove_stale_temporaries(run);
    if (!options.variant.empty())
      throw InputError("--resume: --variant cannot change a run's config (" +
                       run.config().string() + " holds the variant it was started with)");
    if (!options.overrides.empty())
      throw InputError("--resume: --set cannot change a run's config (" + run.config().string() +
                       "); start a new run");
    r.config_text = read_text(run.config());
    r.config = parse_config(r.config_text, run.config().string());
    if (!options.config_path.empty() && read_config(options.config_path) != r.config)
      throw InputError("--resume: --config '" + options.config_path + "' differs from the run's '" +
                       run.config().string() + "'; resume without --config or start a new run");
    const nlohmann::json info = read_run_info(run.info());
    if (!info.is_object() || !info.contains("data") || !info["data"].is_string())
      throw InputError("'" + run.info().string() + "': expected a string field \"data\"");
    const std::string recorded = info["data"].get<std::string>();
    if (r.data_dir.empty()) r.data_dir = recorded;
    if (fs::weakly_canonical(r.data_dir) != fs::weakly_canonical(recorded))
      throw InputError("--resume: --data '" + r.data_dir + "' differs from the run's data '" +
                       recorded + "'");
    // A resumed run keeps the stage it was started with unless asked for more (a finished
    // Stage I run resumed with --stage all goes on into the alternation).
    if (options.stage == Stage::kDefault && info.value("stage", "I") == "all")
      r.stage = Stage::kAll;
  } else {
    if (options.config_path.empty()) throw InputError("--config: a config file is required");
    if (r.data_dir.empty()) throw InputError("--data: a dataset folder is required");
    r.config = read_config(options.config_path, options.overrides);
    const Variant variant =
        options.variant.empty() ? Variant::kArapDiffusion : parse_variant(options.variant);
    r.config = apply_variant(r.config, variant);
    // The run's config.toml is the merged result, so the run records what it trained with.
    r.config_text = options.overrides.empty() && variant == Variant::kArapDiffusion
                        ? read_text(options.config_path)
                        : to_toml(r.config);
    if (fs::exists(run.root) && !(fs::is_directory(run.root) && fs::is_empty(run.root)))
      throw occupied(run);
  }
  return r;
}

// The state of a resumed run from RUN/checkpoints/last.pt; a run resumed with --stage all
// records that in run.json.
RunState resume_run(const OpenedRun& opened, const geometry::ShapeCollection& data,
                    const torch::Device& device, std::ostream& out) {
  const RunFolder& run = opened.run;
  RunState state = load_checkpoint(run.last().string(), opened.config, device);
  if (state.train_indices != data.split.train)
    throw InputError("--resume: the data's training split differs from the run's");
  out << "resuming " << run.root.string() << " at " << phase_name(state.phase) << " epoch "
      << state.epoch;
  if (state.phase == Phase::kDecoder || state.phase == Phase::kLatent)
    out << " of round " << state.round + 1;
  out << "\n";
  if (opened.stage == Stage::kAll) {
    nlohmann::json info = read_run_info(run.info());
    if (info.value("stage", "I") != "all") {
      info["stage"] = "all";
      write_text(run.info(), info.dump(2) + "\n");
    }
  }
  return state;
}

// The run folder appears complete or not at all: config, run.json and the epoch-0 checkpoint
// of `state` are written into a hidden sibling that is renamed into place, so a run killed at
// any moment afterwards can be resumed. Creations in one parent folder take turns (a lock on the
// parent for the moment of creation), so of two new runs into one --out exactly one is created
// and the other is refused naming it; the new run's lock is taken before it appears.
void create_run_folder(OpenedRun& opened, const TrainOptions& options, RunState& state) {
  const RunFolder& run = opened.run;
  const fs::path parent = fs::absolute(run.root).parent_path();
  fs::create_directories(parent);
  const geometry::FileLock creating(parent.string(), "folder '" + parent.string() + "'",
                                    geometry::FileLock::Wait::kYes);
  if (fs::exists(run.root) && !(fs::is_directory(run.root) && fs::is_empty(run.root)))
    throw occupied(run);
  const RunFolder staging{parent / ("." + run.root.filename().string() + ".tmp-arapd-train")};
  fs::remove_all(staging.root);
  try {
    fs::create_directories(staging.checkpoints());
    opened.lock.emplace(staging.lock().string(), "run folder '" + run.root.string() + "'");
    write_text(staging.config(), opened.config_text);
    nlohmann::json info = {{"data", fs::absolute(opened.data_dir).string()},
                           {"stage", opened.stage == Stage::kAll ? "all" : "I"},
                           {"config_source", options.config_path},
                           {"overrides", options.overrides},
                           {"gpu_backend", gpu::backend_kind_name(options.gpu_backend)}};
    if (!opened.hierarchy_note.empty()) info["hierarchy"] = opened.hierarchy_note;
    write_text(staging.info(), info.dump(2) + "\n");
    if (!opened.hierarchy_note.empty())
      JsonLog(staging.log().string())
          .write({{"event", "hierarchy"}, {"note", opened.hierarchy_note}});
    save_checkpoint(staging.last().string(), state);
    if (fs::exists(run.root)) fs::remove(run.root);  // an empty folder (checked above)
    fs::rename(staging.root, run.root);
  } catch (...) {
    opened.lock.reset();
    std::error_code ignored;
    fs::remove_all(staging.root, ignored);
    throw;
  }
}

// One call's training of an opened run: the state, the log, the progress bar, the checkpoints
// and the summary, shared by Stage I and the rounds.
class Session {
 public:
  Session(const TrainOptions& options, const OpenedRun& opened, RunState& state,
          TrainSummary& summary)
      : options_(options),
        run_(opened.run),
        config_(opened.config),
        out_(options.out ? *options.out : std::cout),
        state_(state),
        summary_(summary),
        log_(opened.run.log().string()) {}

  // Stage I from wherever the state stands (the autoencoder epochs, encoding, the diffusion
  // epochs), then stage1.pt.
  // normals: the training clouds' normals of an implicit run (undefined: none, or a mesh run).
  void stage_one(const torch::Tensor& shapes, const torch::Tensor& normals = {},
                 gpu::Backend* backend = nullptr);
  // The rounds of Stages II and III from wherever the state stands, then final.pt.
  void rounds(const torch::Tensor& shapes, const torch::Tensor& normals,
              const geometry::ShapeCollection& data, const std::string& data_dir,
              gpu::Backend& backend);
  // The call's closing log line and summary fields.
  void finish(Stage stage, std::chrono::steady_clock::time_point call_start);

 private:
  void checkpoint(const char* why);
  void copy_last_to(const fs::path& to);
  void after_epoch(int epoch, int total);
  void on_epoch(Phase phase, int epoch, double loss, double items, double seconds);
  void on_round_epoch(Phase phase, int epoch, const RoundMeasures& m, double items, double seconds);
  void round(const AlternationData& alternation, const torch::Tensor& shapes,
             const geometry::ShapeCollection& data, const std::string& data_dir,
             gpu::Backend& backend);
  void start_progress(const std::string& label, int total, const char* unit) {
    progress_ =
        std::make_unique<Progress>(label, total, state_.epoch, unit, out_, options_.terminal);
  }

  const TrainOptions& options_;
  const RunFolder& run_;
  const Config& config_;
  std::ostream& out_;
  RunState& state_;
  TrainSummary& summary_;
  JsonLog log_;
  int epochs_this_call_ = 0;
  std::unique_ptr<Progress> progress_;
  RoundMeasures round_measures_;  // the last epoch's of each stage, for the round's log line
};

void Session::checkpoint(const char* why) {
  save_checkpoint(run_.last().string(), state_);
  summary_.checkpoint = run_.last().string();
  log_.write({{"event", "checkpoint"},
              {"why", why},
              {"phase", phase_name(state_.phase)},
              {"round", state_.round},
              {"epoch", state_.epoch}});
}

void Session::copy_last_to(const fs::path& to) {
  write_text(to, read_text(run_.last()));
}

// Periodic checkpoints and the test hook, after every epoch of every phase.
void Session::after_epoch(int epoch, int total) {
  const int every = config_.run.checkpoint_every;
  if (every > 0 && epoch % every == 0 && epoch < total) checkpoint("periodic");
  ++epochs_this_call_;
  if (options_.stop_after_epochs >= 0 && epochs_this_call_ >= options_.stop_after_epochs)
    throw TrainingStopped("stopped after " + std::to_string(epochs_this_call_) +
                          " epoch(s) as asked");
}

void Session::on_epoch(Phase phase, int epoch, double loss, double items, double seconds) {
  const bool autoencoder = phase == Phase::kAutoencoder;
  (autoencoder ? summary_.autoencoder_seconds : summary_.diffusion_seconds) += seconds;
  (autoencoder ? summary_.autoencoder_loss : summary_.diffusion_loss) = loss;
  nlohmann::json line = {
      {"stage", "I"},      {"phase", phase_name(phase)},
      {"epoch", epoch},    {"step", state_.step},
      {"loss", loss},      {autoencoder ? "shapes_per_s" : "codes_per_s", items / seconds},
      {"seconds", seconds}};
  if (autoencoder && config_.autoencoder.arap_weight > 0) line["l_reg"] = state_.epoch_l_reg;
  if (autoencoder && state_.is_implicit()) {
    if (config_.implicit.loss == ImplicitLoss::kSald) {
      line["sald_distance"] = state_.epoch_surface;  // mean | |g| - h |, data units
      line["sald_derivative"] = state_.epoch_eikonal;
    } else {
      line["surface"] = state_.epoch_surface;  // mean g(p, z)^2, data units squared
      line["eikonal"] = state_.epoch_eikonal;
      line["normal"] = state_.epoch_normal;
      if (config_.implicit.distance_weight > 0) line["distance"] = state_.epoch_distance;
    }
    if (config_.autoencoder.variational) line["kl"] = state_.epoch_kl;
    if (config_.autoencoder.arap_weight > 0) line["skipped"] = state_.epoch_skipped;
  }
  log_.write(line);
  if (progress_) progress_->update(epoch, loss, items, seconds);
  after_epoch(epoch, autoencoder ? config_.autoencoder.epochs : config_.diffusion.epochs);
}

void Session::on_round_epoch(Phase phase, int epoch, const RoundMeasures& m, double items,
                             double seconds) {
  const bool decoder = phase == Phase::kDecoder;
  nlohmann::json line = {{"stage", decoder ? "II" : "III"},
                         {"phase", phase_name(phase)},
                         {"round", state_.round + 1},
                         {"epoch", epoch},
                         {"step", state_.step},
                         {"seconds", seconds}};
  double loss = 0.0;
  if (decoder) {
    summary_.decoder_seconds += seconds;
    line["reconstruction"] = m.reconstruction;
    if (config_.stages.decoder_regularizer) line["l_reg"] = m.l_reg;
    line["shapes_per_s"] = items / seconds;
    if (state_.is_implicit() && config_.stages.decoder_regularizer) {
      line["mesh_seconds"] = m.mesh_seconds;
      line["regularizer_seconds"] = m.regularizer_seconds;  // derivatives, KKT solves, backward
      line["skipped"] = m.skipped;                          // codes with a singular KKT system
    }
    round_measures_.reconstruction = m.reconstruction;
    round_measures_.l_reg = m.l_reg;
    loss = m.reconstruction;
  } else {
    summary_.latent_seconds += seconds;
    line["loss"] = m.data_loss;
    line["synthetic_loss"] = m.synthetic_loss;
    line["mean_w"] = m.mean_weight;
    line["mean_r_deform"] = m.mean_score;
    line["codes_per_s"] = items / seconds;
    line["sample_seconds"] = m.sample_seconds;
    line["score_seconds"] = m.score_seconds;
    if (m.scored > 0) line["scored_per_s"] = double(m.scored) / m.score_seconds;
    if (state_.is_implicit()) {
      line["mesh_seconds"] = m.mesh_seconds;  // part of score_seconds
      line["gated"] = m.gated;                // w = 0: not genus 0, or no deformation path
    }
    round_measures_.data_loss = m.data_loss;
    round_measures_.synthetic_loss = m.synthetic_loss;
    round_measures_.mean_weight = m.mean_weight;
    round_measures_.mean_score = m.mean_score;
    loss = m.data_loss;
  }
  log_.write(line);
  if (progress_) progress_->update(epoch, loss, items, seconds);
  after_epoch(epoch, decoder ? config_.stages.autoencoder_epochs : config_.stages.diffusion_epochs);
}

void Session::stage_one(const torch::Tensor& shapes, const torch::Tensor& normals,
                        gpu::Backend* backend) {
  const auto callback = [this](Phase phase, int epoch, double loss, double items, double seconds) {
    on_epoch(phase, epoch, loss, items, seconds);
  };
  if (state_.phase == Phase::kAutoencoder) {
    start_progress("stage I autoencoder", config_.autoencoder.epochs, "shapes");
    if (state_.is_implicit())
      train_implicit_autoencoder(state_, shapes, normals, callback, backend);
    else
      train_autoencoder(state_, shapes, callback);
    progress_->finish();
    encode_training_set(state_, shapes);
    log_.write({{"stage", "I"},
                {"event", "encoded"},
                {"codes", state_.codes.size(0)},
                {"sigma_data", state_.sigma_data}});
    out_ << "encoded " << state_.codes.size(0)
         << " training shapes; sigma_data = " << state_.sigma_data << "\n";
    // The ARAPReg baseline samples its prior: there is no latent model to train.
    if (config_.diffusion.generator == Generator::kPrior) state_.phase = Phase::kDone;
    checkpoint("autoencoder done");
  }
  const bool ran = state_.phase == Phase::kDiffusion || state_.phase == Phase::kAutoencoder;
  if (state_.phase == Phase::kDiffusion) {
    start_progress("stage I diffusion", config_.diffusion.epochs, "codes");
    train_diffusion(state_, callback);
    progress_->finish();
    checkpoint("stage I done");
  }
  if (!fs::is_regular_file(run_.stage1()) && state_.phase == Phase::kDone)
    copy_last_to(run_.stage1());
  if (ran || state_.phase == Phase::kDone) {
    summary_.sigma_data = state_.sigma_data;
    log_.write({{"stage", "I"},
                {"event", "done"},
                {"seconds", summary_.autoencoder_seconds + summary_.diffusion_seconds},
                {"autoencoder_seconds", summary_.autoencoder_seconds},
                {"diffusion_seconds", summary_.diffusion_seconds}});
    out_ << "stage I done; checkpoint " << run_.stage1().string() << "\n";
  }
}

void Session::rounds(const torch::Tensor& shapes, const torch::Tensor& normals,
                     const geometry::ShapeCollection& data, const std::string& data_dir,
                     gpu::Backend& backend) {
  const StagesConfig& st = config_.stages;
  const AlternationData alternation = make_alternation_data(state_, shapes, backend, normals);
  if (state_.phase == Phase::kDone) {
    state_.phase = st.rounds > 0 ? Phase::kDecoder : Phase::kFinished;
    state_.epoch = 0;
    state_.round = 0;
    if (st.rounds == 0) out_ << "stages.rounds = 0: no alternation (NoReg)\n";
  }
  while (state_.phase == Phase::kDecoder || state_.phase == Phase::kLatent)
    round(alternation, shapes, data, data_dir, backend);
  if (state_.phase == Phase::kFinished) {
    if (!fs::is_regular_file(run_.final_checkpoint())) copy_last_to(run_.final_checkpoint());
    out_ << "alternation done (" << st.rounds << " rounds); checkpoint "
         << run_.final_checkpoint().string() << "\n";
  }
}

// The measures of round `round` (1-based) that log.jsonl holds so far: the last Stage II and the
// last Stage III epoch's. A run resumed inside a round has them only there (issue 16: before,
// the round's line logged l_reg 0 after a resume past Stage II).
namespace {
RoundMeasures logged_round_measures(const std::string& log_path, int round) {
  RoundMeasures m;
  std::ifstream in(log_path);
  std::string text;
  while (std::getline(in, text)) {
    const nlohmann::json j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
    if (!j.is_object() || !j.contains("epoch") || j.value("round", -1) != round) continue;
    const std::string stage = j.value("stage", "");
    if (stage == "II" && j.contains("l_reg")) {
      m.l_reg = j.value("l_reg", 0.0);
      m.reconstruction = j.value("reconstruction", 0.0);
    } else if (stage == "III" && j.contains("mean_w")) {
      m.data_loss = j.value("loss", 0.0);
      m.synthetic_loss = j.value("synthetic_loss", 0.0);
      m.mean_weight = j.value("mean_w", 0.0);
      m.mean_score = j.value("mean_r_deform", 0.0);
    }
  }
  return m;
}
}  // namespace

// One round from wherever the state stands in it: Stage II, the scores of Stage III, Stage III,
// then round_NN.pt and the round's estimates.
void Session::round(const AlternationData& alternation, const torch::Tensor& shapes,
                    const geometry::ShapeCollection& data, const std::string& data_dir,
                    gpu::Backend& backend) {
  const StagesConfig& st = config_.stages;
  const auto callback = [this](Phase phase, int epoch, const RoundMeasures& m, double items,
                               double seconds) {
    on_round_epoch(phase, epoch, m, items, seconds);
  };
  const std::string round_label =
      "round " + std::to_string(state_.round + 1) + "/" + std::to_string(st.rounds);
  round_measures_ = logged_round_measures(log_.path(), state_.round + 1);
  if (state_.phase == Phase::kDecoder) {
    // NoDeReg (decoder_regularizer = false) keeps Stage II's epochs without l_reg: the decoder
    // trains as long as in every variant (issue 16: equal budgets).
    start_progress(
        std::string(st.decoder_regularizer ? "stage II " : "stage II (no l_reg) ") + round_label,
        st.autoencoder_epochs, "shapes");
    train_decoder_stage(state_, alternation, callback);
    progress_->finish();
    const auto scoring = std::chrono::steady_clock::now();
    begin_latent_stage(state_, alternation);
    log_.write(
        {{"stage", "III"},
         {"event", "scored"},
         {"round", state_.round + 1},
         {"eta", state_.eta},
         {"sigma_0", state_.sigma_0},
         {"seconds",
          std::chrono::duration<double>(std::chrono::steady_clock::now() - scoring).count()}});
    checkpoint("stage II done");
  }
  if (config_.diffusion.generator != Generator::kPrior) {
    start_progress("stage III " + round_label, st.diffusion_epochs, "codes");
    train_latent_stage(state_, alternation, callback);
    progress_->finish();
  }
  ++state_.round;
  state_.phase = state_.round >= st.rounds ? Phase::kFinished : Phase::kDecoder;
  state_.epoch = 0;
  checkpoint("round done");
  char name[32];
  std::snprintf(name, sizeof name, "round_%02d.pt", state_.round);
  copy_last_to(run_.checkpoints() / name);
  const RoundEstimates estimates = estimate_round(state_, shapes, data, data_dir, backend);
  log_.write({{"event", "round"},
              {"round", state_.round},
              {"d_W", estimates.d_w},
              {"e_t", estimates.e_t},
              {"estimate_samples", estimates.samples},
              {"estimate_fits", estimates.fits},
              {"estimate_seconds", estimates.seconds},
              {"l_reg", round_measures_.l_reg},
              {"reconstruction", round_measures_.reconstruction},
              {"mean_w", round_measures_.mean_weight},
              {"mean_r_deform", round_measures_.mean_score},
              {"eta", state_.eta},
              {"sigma_0", state_.sigma_0},
              {"checkpoint", (run_.checkpoints() / name).string()}});
  out_ << round_label << " done: l_reg " << round_measures_.l_reg << ", mean w "
       << round_measures_.mean_weight << ", eta " << state_.eta << ", sigma_0 " << state_.sigma_0;
  if (estimates.samples > 0) out_ << ", d_W ~ " << estimates.d_w;
  if (estimates.fits > 0) out_ << ", e_t ~ " << estimates.e_t;
  out_ << "\n";
  ++summary_.rounds;
}

void Session::finish(Stage stage, std::chrono::steady_clock::time_point call_start) {
  const bool prior = config_.diffusion.generator == Generator::kPrior;
  summary_.autoencoder_epochs =
      state_.phase == Phase::kAutoencoder ? state_.epoch : config_.autoencoder.epochs;
  summary_.diffusion_epochs = state_.phase == Phase::kAutoencoder ? 0
                              : state_.phase == Phase::kDiffusion ? state_.epoch
                              : prior                             ? 0
                                                                  : config_.diffusion.epochs;
  summary_.sigma_data = state_.sigma_data;
  summary_.completed_rounds = state_.round;
  summary_.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - call_start).count();
  log_.write({{"event", "done"},
              {"stage", stage == Stage::kAll ? "all" : "I"},
              {"seconds", summary_.seconds},
              {"autoencoder_seconds", summary_.autoencoder_seconds},
              {"diffusion_seconds", summary_.diffusion_seconds},
              {"decoder_seconds", summary_.decoder_seconds},
              {"latent_seconds", summary_.latent_seconds}});
  out_ << "done in " << summary_.seconds << " s\n";
}

}  // namespace

TrainSummary train(const TrainOptions& options) {
  const auto call_start = std::chrono::steady_clock::now();
  std::ostream& out = options.out ? *options.out : std::cout;
  // Config, data and run folder are all checked before anything is created.
  OpenedRun opened = open_run(options);
  // Threads are set before any parallel work (reading, decimation): set later, the single-
  // threaded demo trains ~2x slower here (measured; the OpenMP team is already up by then).
  const int threads = set_torch_threads(opened.config.run.threads);
  const geometry::ShapeCollection data =
      read_training_collection(opened.data_dir, opened.config,
                               options.resume ? opened.run.config().string() : options.config_path);
  const bool implicit =
      opened.config.autoencoder.architecture == AutoencoderArchitecture::kImplicit;
  const Placement placement = decide_placement(options.gpu_backend);
  const torch::Device& device = placement.network;
  // The kernel backend that scores in Stage III and estimates the rounds' d_W and e_t.
  std::unique_ptr<gpu::Backend> backend;
  // GenCorres' Stage I meshes prior codes on it too.
  if (opened.stage == Stage::kAll || (implicit && opened.config.autoencoder.arap_weight > 0))
    backend = make_kernel_backend(placement);

  TrainSummary summary;
  // The training shapes (S_train, n, 3), or an implicit run's clouds (S_train, m, 3) and their
  // normals where the collection has them.
  const torch::Tensor shapes = training_shapes(data, device);
  torch::Tensor normals;
  if (implicit && data.normals.num_shapes > 0)
    normals = to_tensor(data.normals, data.split.train, device);
  RunState state;
  if (options.resume) {
    state = resume_run(opened, data, device, out);
  } else if (implicit) {
    if (opened.config.implicit.encoder_points > shapes.size(1) ||
        opened.config.implicit.centroids.front() > shapes.size(1))
      throw InputError(
          "data '" + opened.data_dir + "': clouds of " + std::to_string(shapes.size(1)) +
          " points, fewer than the config's implicit.encoder_points (" +
          std::to_string(opened.config.implicit.encoder_points) + ") or implicit.centroids[0] (" +
          std::to_string(opened.config.implicit.centroids.front()) + ")");
    state = make_stage_one_implicit(opened.config, shapes, data.split.train, device);
    create_run_folder(opened, options, state);
  } else {
    state = make_stage_one(opened.config, data.template_mesh, shapes, data.split.train, device,
                           &opened.hierarchy_note);
    if (!opened.hierarchy_note.empty()) {
      // The run records what it trains: the levels used, and why, atop its config.toml.
      opened.config = state.config;
      opened.config_text = "# arapd-train: " + opened.hierarchy_note + "\n" + to_toml(state.config);
      const std::size_t levels = state.config.autoencoder.pooling.size();
      out << "mesh hierarchy: " << opened.hierarchy_note << "; training with " << levels
          << " pooling level" << (levels == 1 ? "" : "s")
          << " (autoencoder.channels and pooling as recorded in RUN/config.toml)\n";
    }
    create_run_folder(opened, options, state);
  }
  out << placement.why << "; " << threads << " thread(s); " << shapes.size(0)
      << " training shapes of " << shapes.size(1) << (implicit ? " points" : " vertices")
      << (implicit ? (normals.defined() ? " with normals" : " without normals") : "") << "\n";

  Session session(options, opened, state, summary);
  if (options.stop_after_epochs == 0)
    throw TrainingStopped("stopped before the first epoch as asked");
  session.stage_one(shapes, normals, backend.get());
  if (opened.stage == Stage::kAll) session.rounds(shapes, normals, data, opened.data_dir, *backend);
  session.finish(opened.stage, call_start);
  return summary;
}

}  // namespace arapd::learn
