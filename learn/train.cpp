#include "learn/train.h"

#include <chrono>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "geometry/error.h"
#include "geometry/file_util.h"
#include "geometry/shape_collection.h"
#include "learn/device.h"
#include "learn/json_log.h"
#include "learn/progress.h"
#include "learn/stage_one.h"
#include "learn/tensor_convert.h"

namespace arapd::learn {
namespace fs = std::filesystem;
namespace {

using geometry::InputError;

std::string read_text(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError("cannot read '" + path.string() + "'");
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

// Files of the staging folder: its rename into place makes them appear atomically.
void write_text(const fs::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out || !(out << text) || !out.flush())
    throw std::runtime_error("cannot write '" + path.string() + "'");
}

struct RunFolder {
  fs::path root;
  fs::path config() const { return root / "config.toml"; }
  fs::path info() const { return root / "run.json"; }
  fs::path log() const { return root / "log.jsonl"; }
  fs::path checkpoints() const { return root / "checkpoints"; }
  fs::path last() const { return checkpoints() / "last.pt"; }
  fs::path stage1() const { return checkpoints() / "stage1.pt"; }
};

const char* phase_name(Phase phase) {
  switch (phase) {
    case Phase::kAutoencoder:
      return "autoencoder";
    case Phase::kDiffusion:
      return "diffusion";
    case Phase::kDone:
      return "done";
  }
  return "?";
}

// The training shapes of a mesh collection as (S_train, n, 3) on `device`.
torch::Tensor training_shapes(const geometry::ShapeCollection& data, const torch::Device& device) {
  return to_tensor(data.shapes, data.split.train, device);
}

geometry::ShapeCollection read_mesh_collection(const std::string& dir) {
  geometry::ShapeCollection data = geometry::read_shape_collection(dir);
  if (data.manifest.kind != geometry::CollectionKind::kMesh)
    throw InputError("data '" + dir +
                     "': manifest.json kind is \"points\"; Stage I's mesh autoencoder needs kind "
                     "\"mesh\" (shapes sharing template.ply's connectivity)");
  if (data.split.train.empty())
    throw InputError("data '" + dir + "': split.json has no training shapes");
  return data;
}

}  // namespace

TrainSummary train(const TrainOptions& options) {
  const auto call_start = std::chrono::steady_clock::now();
  std::ostream& out = options.out ? *options.out : std::cout;
  if (options.stage == Stage::kAll)
    throw InputError(
        "--stage all: stages II and III (decoder and diffusion refinement) are not implemented "
        "yet; run --stage I");
  if (options.run_dir.empty()) throw InputError("--out: the run folder is required");
  fs::path root = fs::path(options.run_dir).lexically_normal();
  if (root.filename().empty()) root = root.parent_path();  // "runs/x/" -> "runs/x"
  RunFolder run{root};

  // Config, data and run folder are all checked before anything is created.
  Config config;
  std::string config_text;
  std::string data_dir = options.data_dir;
  if (options.resume) {
    if (!fs::is_regular_file(run.config()) || !fs::is_regular_file(run.last()))
      throw InputError("--resume: '" + run.root.string() +
                       "' is not a run folder with a checkpoint (expected config.toml and "
                       "checkpoints/last.pt)");
    config_text = read_text(run.config());
    config = parse_config(config_text, run.config().string());
    if (!options.config_path.empty() && read_config(options.config_path) != config)
      throw InputError("--resume: --config '" + options.config_path + "' differs from the run's '" +
                       run.config().string() + "'; resume without --config or start a new run");
    const nlohmann::json info = nlohmann::json::parse(read_text(run.info()));
    const std::string recorded = info.at("data").get<std::string>();
    if (data_dir.empty()) data_dir = recorded;
    if (fs::weakly_canonical(data_dir) != fs::weakly_canonical(recorded))
      throw InputError("--resume: --data '" + data_dir + "' differs from the run's data '" +
                       recorded + "'");
  } else {
    if (options.config_path.empty()) throw InputError("--config: a config file is required");
    if (data_dir.empty()) throw InputError("--data: a dataset folder is required");
    config_text = read_text(options.config_path);
    config = parse_config(config_text, options.config_path);
    if (fs::exists(run.root) && !(fs::is_directory(run.root) && fs::is_empty(run.root)))
      throw InputError("--out: '" + run.root.string() +
                       "' exists and is not empty; use --resume to continue it or pick another "
                       "folder");
  }
  // Threads are set before any parallel work (reading, decimation): set later, the single-
  // threaded demo trains ~2x slower here (measured; the OpenMP team is already up by then).
  const int threads = set_torch_threads(config.run.threads);
  const geometry::ShapeCollection data = read_mesh_collection(data_dir);
  std::string device_note;
  const torch::Device device = network_device(options.gpu_backend, &device_note);

  TrainSummary summary;
  StageOneState state;
  const torch::Tensor shapes = training_shapes(data, device);
  if (options.resume) {
    state = load_checkpoint(run.last().string(), config, device);
    if (state.train_indices != data.split.train)
      throw InputError("--resume: the data's training split differs from the run's");
    out << "resuming " << run.root.string() << " at " << phase_name(state.phase) << " epoch "
        << state.epoch << "\n";
  } else {
    state = make_stage_one(config, data.template_mesh, shapes, data.split.train, device);
    // The run folder appears complete or not at all: config, run.json and the epoch-0
    // checkpoint are written into a hidden sibling that is renamed into place, so a run killed
    // at any moment afterwards can be resumed.
    const fs::path parent = fs::absolute(run.root).parent_path();
    fs::create_directories(parent);
    const RunFolder staging{parent / ("." + run.root.filename().string() + ".tmp-arapd-train")};
    fs::remove_all(staging.root);
    try {
      fs::create_directories(staging.checkpoints());
      write_text(staging.config(), config_text);
      nlohmann::json info = {{"data", fs::absolute(data_dir).string()},
                             {"stage", "I"},
                             {"config_source", options.config_path},
                             {"gpu_backend", options.gpu_backend}};
      write_text(staging.info(), info.dump(2) + "\n");
      save_checkpoint(staging.last().string(), state);
      if (fs::exists(run.root)) fs::remove(run.root);  // an empty folder (checked above)
      fs::rename(staging.root, run.root);
    } catch (...) {
      fs::remove_all(staging.root);
      throw;
    }
  }
  out << device_note << ", " << threads << " thread(s); " << shapes.size(0)
      << " training shapes of " << shapes.size(1) << " vertices\n";

  JsonLog log(run.log().string());
  int epochs_this_call = 0;
  std::unique_ptr<Progress> progress;
  auto checkpoint = [&](const char* why) {
    save_checkpoint(run.last().string(), state);
    summary.checkpoint = run.last().string();
    log.write({{"event", "checkpoint"},
               {"why", why},
               {"phase", phase_name(state.phase)},
               {"epoch", state.epoch}});
  };
  auto on_epoch = [&](Phase phase, int epoch, double loss, double items, double seconds) {
    const bool autoencoder = phase == Phase::kAutoencoder;
    (autoencoder ? summary.autoencoder_seconds : summary.diffusion_seconds) += seconds;
    (autoencoder ? summary.autoencoder_loss : summary.diffusion_loss) = loss;
    log.write({{"stage", "I"},
               {"phase", phase_name(phase)},
               {"epoch", epoch},
               {"step", state.step},
               {"loss", loss},
               {autoencoder ? "shapes_per_s" : "codes_per_s", items / seconds},
               {"seconds", seconds}});
    if (progress) progress->update(epoch, loss, items, seconds);
    const int every = config.run.checkpoint_every;
    const int total = autoencoder ? config.autoencoder.epochs : config.diffusion.epochs;
    if (every > 0 && epoch % every == 0 && epoch < total) checkpoint("periodic");
    ++epochs_this_call;
    if (options.stop_after_epochs >= 0 && epochs_this_call >= options.stop_after_epochs)
      throw TrainingStopped("stopped after " + std::to_string(epochs_this_call) +
                            " epoch(s) as asked");
  };

  if (options.stop_after_epochs == 0)
    throw TrainingStopped("stopped before the first epoch as asked");
  if (state.phase == Phase::kAutoencoder) {
    progress = std::make_unique<Progress>("stage I autoencoder", config.autoencoder.epochs,
                                          state.epoch, "shapes", out, options.terminal);
    train_autoencoder(state, shapes, on_epoch);
    progress->finish();
    encode_training_set(state, shapes);
    log.write({{"stage", "I"},
               {"event", "encoded"},
               {"codes", state.codes.size(0)},
               {"sigma_data", state.sigma_data}});
    out << "encoded " << state.codes.size(0)
        << " training shapes; sigma_data = " << state.sigma_data << "\n";
    checkpoint("autoencoder done");
  }
  if (state.phase == Phase::kDiffusion) {
    progress = std::make_unique<Progress>("stage I diffusion", config.diffusion.epochs, state.epoch,
                                          "codes", out, options.terminal);
    train_diffusion(state, on_epoch);
    progress->finish();
    checkpoint("stage I done");
    geometry::detail::write_atomically(run.stage1().string(), [&](const std::string& temporary) {
      return fs::copy_file(run.last(), temporary, fs::copy_options::overwrite_existing);
    });
  }
  summary.autoencoder_epochs =
      state.phase == Phase::kAutoencoder ? state.epoch : config.autoencoder.epochs;
  summary.diffusion_epochs = state.phase == Phase::kDone        ? config.diffusion.epochs
                             : state.phase == Phase::kDiffusion ? state.epoch
                                                                : 0;
  summary.sigma_data = state.sigma_data;
  summary.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - call_start).count();
  log.write({{"stage", "I"},
             {"event", "done"},
             {"seconds", summary.seconds},
             {"autoencoder_seconds", summary.autoencoder_seconds},
             {"diffusion_seconds", summary.diffusion_seconds}});
  out << "stage I done in " << summary.seconds << " s; checkpoint " << run.stage1().string()
      << "\n";
  return summary;
}

}  // namespace arapd::learn
