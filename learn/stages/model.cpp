#include "learn/stages/model.h"

#include <ATen/CPUGeneratorImpl.h>

#include <filesystem>
#include <limits>

#include <nlohmann/json.hpp>

#include "geometry/core/error.h"
#include "geometry/core/file_util.h"
#include "learn/common/placement.h"
#include "learn/common/tensor_convert.h"
#include "learn/common/torch_threads.h"
#include "learn/diffusion/draw_codes.h"
#include "learn/implicit/implicit_mesh.h"
#include "learn/implicit/implicit_scoring.h"
#include "learn/stages/alternation.h"
#include "learn/stages/checkpoint.h"
#include "learn/stages/scoring.h"
#include "learn/stages/stage_one.h"

namespace arapd::learn {
namespace fs = std::filesystem;

struct TrainedModel::State {
  RunState stage;
  std::string data_dir;
  std::string checkpoint_path, checkpoint_note;
};

TrainedModel::TrainedModel(std::unique_ptr<State> state) : state_(std::move(state)) {}
TrainedModel::TrainedModel(TrainedModel&&) noexcept = default;
TrainedModel& TrainedModel::operator=(TrainedModel&&) noexcept = default;
TrainedModel::~TrainedModel() = default;

TrainedModel TrainedModel::load(const std::string& run_dir, gpu::BackendKind gpu_backend,
                                const std::string& checkpoint_name) {
  return load(run_dir, decide_placement(gpu_backend), checkpoint_name);
}

std::string TrainedModel::check_run(const std::string& run_dir,
                                    const std::string& checkpoint_name) {
  const fs::path root(run_dir);
  if (!fs::is_regular_file(root / "config.toml"))
    throw geometry::InputError("--run '" + run_dir + "': no config.toml (not a run folder)");
  fs::path checkpoint = root / "checkpoints" / (checkpoint_name + ".pt");
  if (checkpoint_name.empty()) {
    checkpoint = root / "checkpoints" / "final.pt";
    if (!fs::is_regular_file(checkpoint)) checkpoint = root / "checkpoints" / "stage1.pt";
  }
  if (!fs::is_regular_file(checkpoint))
    throw geometry::InputError(
        "--run '" + run_dir + "': no " + checkpoint.string() +
        (checkpoint_name.empty() || checkpoint_name == "stage1"
             ? " (Stage I has not finished; resume it with arapd-train --resume)"
             : " (no checkpoint of that name)"));
  return checkpoint.string();
}

TrainedModel TrainedModel::load(const std::string& run_dir, const Placement& placement,
                                const std::string& checkpoint_name) {
  const fs::path root(run_dir);
  const fs::path config_path = root / "config.toml";
  const fs::path checkpoint = check_run(run_dir, checkpoint_name);
  const std::string note = checkpoint_name.empty() && checkpoint.filename() == "stage1.pt"
                               ? "final.pt absent (no finished --stage all): the Stage I model"
                               : "";
  const Config config = read_config(config_path.string());
  const torch::Device& device = placement.network;
  set_torch_threads(config.run.threads);
  auto state = std::make_unique<State>();
  state->stage = load_checkpoint(checkpoint.string(), config, device);
  if (state->stage.is_implicit())
    state->stage.implicit->eval();
  else
    state->stage.autoencoder->eval();
  state->stage.denoiser_ema->eval();
  state->checkpoint_path = checkpoint.string();
  state->checkpoint_note = note;
  const fs::path info_path = root / "run.json";
  if (fs::is_regular_file(info_path)) {
    try {
      const nlohmann::json info = nlohmann::json::parse(geometry::read_file_bytes(info_path));
      state->data_dir = info.value("data", "");
    } catch (const nlohmann::json::exception& e) {
      throw geometry::InputError("'" + info_path.string() + "' is not a valid run.json (" +
                                 e.what() + ")");
    }
  }
  return TrainedModel(std::move(state));
}

namespace {
// The mesh path's calls on an implicit run: a clear error instead of an empty template.
void require_mesh_run(const RunState& state, const char* what) {
  if (state.is_implicit())
    throw geometry::InputError(std::string(what) +
                               ": the run is of the implicit path (autoencoder.architecture = "
                               "\"implicit\"), which has no template mesh; its shapes are "
                               "surfaces meshed per code");
}
}  // namespace

bool TrainedModel::is_implicit() const {
  return state_->stage.is_implicit();
}

const geometry::TriMesh& TrainedModel::template_mesh() const {
  require_mesh_run(state_->stage, "template_mesh");
  return state_->stage.hierarchy.meshes.front();
}

int TrainedModel::latent_dim() const {
  return state_->stage.config.autoencoder.latent_dim;
}

std::int64_t TrainedModel::num_vertices() const {
  require_mesh_run(state_->stage, "num_vertices");
  return state_->stage.hierarchy.num_vertices(0);
}

const std::string& TrainedModel::data_dir() const {
  return state_->data_dir;
}

const std::string& TrainedModel::checkpoint_path() const {
  return state_->checkpoint_path;
}

const std::string& TrainedModel::checkpoint_note() const {
  return state_->checkpoint_note;
}

TrainedModel::Provenance TrainedModel::provenance() const {
  const RunState& s = state_->stage;
  return {phase_name(s.phase), static_cast<int>(s.round), static_cast<int>(s.epoch),
          static_cast<std::int64_t>(s.step)};
}

Eigen::MatrixXd TrainedModel::sample_codes(std::int64_t count, std::uint64_t seed,
                                           int sampler_steps) {
  at::Generator generator = at::make_generator<at::CPUGeneratorImpl>(seed);
  return to_eigen(draw_codes(state_->stage, count, sampler_steps, generator));
}

std::vector<geometry::MatrixX3d> TrainedModel::decode(const Eigen::MatrixXd& codes) {
  if (codes.cols() != latent_dim())
    throw geometry::InputError("decode: codes have " + std::to_string(codes.cols()) +
                               " columns, the model's latent_dim is " +
                               std::to_string(latent_dim()));
  require_mesh_run(state_->stage, "decode");
  torch::NoGradGuard no_grad;
  const torch::Tensor shapes =
      state_->stage.autoencoder->decode(matrix_to_tensor(codes, state_->stage.device));
  std::vector<geometry::MatrixX3d> out;
  for (std::int64_t b = 0; b < shapes.size(0); ++b) out.push_back(to_matrix(shapes, b));
  return out;
}

Eigen::MatrixXd TrainedModel::encode(const std::vector<geometry::MatrixX3d>& shapes) {
  require_mesh_run(state_->stage, "encode");
  torch::NoGradGuard no_grad;
  std::vector<torch::Tensor> parts;
  for (std::size_t i = 0; i < shapes.size(); ++i) {
    if (shapes[i].rows() != num_vertices())
      throw geometry::InputError(
          "encode: shape " + std::to_string(i) + " has " + std::to_string(shapes[i].rows()) +
          " vertices, the model's template has " + std::to_string(num_vertices()));
    parts.push_back(to_tensor(shapes[i], state_->stage.device));
  }
  if (parts.empty()) return Eigen::MatrixXd(0, latent_dim());
  return to_eigen(state_->stage.autoencoder->encode(torch::cat(parts)));
}

std::vector<TrainedModel::Surface> TrainedModel::decode_surfaces(const Eigen::MatrixXd& codes,
                                                                 gpu::Backend& backend) {
  RunState& s = state_->stage;
  if (!s.is_implicit())
    throw geometry::InputError("decode_surfaces: the run is a mesh run; use decode");
  if (codes.cols() != latent_dim())
    throw geometry::InputError("decode_surfaces: codes have " + std::to_string(codes.cols()) +
                               " columns, the model's latent_dim is " +
                               std::to_string(latent_dim()));
  // The run's box and coarse grid, refined to the evaluation's grid_levels.
  ImplicitMeshOptions options = stage_mesh_options(s);
  options.grid.levels = s.config.implicit.grid_levels;
  std::vector<Surface> out;
  for (Eigen::Index i = 0; i < codes.rows(); ++i) {
    const torch::Tensor z = matrix_to_tensor(codes.row(i), torch::kCPU).squeeze(0);
    ImplicitMesh m = mesh_implicit(s.implicit->decoder, z, backend, options);
    Surface r;
    r.mesh = std::move(m.mesh);
    r.components = m.components;
    r.closed = m.closed;
    r.genus = std::move(m.genus);
    r.dropped_components = m.dropped_components;
    r.evaluations = m.evaluations;
    r.dense_samples = m.dense_samples;
    r.seconds = m.grid_seconds + m.marching_seconds;
    out.push_back(std::move(r));
  }
  return out;
}

geometry::ImplicitFunction TrainedModel::implicit_function(const Eigen::VectorXd& code) {
  RunState& s = state_->stage;
  if (!s.is_implicit())
    throw geometry::InputError("implicit_function: the run is a mesh run (no implicit decoder)");
  if (code.size() != latent_dim())
    throw geometry::InputError("implicit_function: the code has " + std::to_string(code.size()) +
                               " entries, the model's latent_dim is " +
                               std::to_string(latent_dim()));
  const torch::Tensor z = matrix_to_tensor(code.transpose(), s.device);
  ImplicitDecoder decoder = s.implicit->decoder;
  return [decoder, z](const geometry::MatrixX3d& points, Eigen::VectorXd& values,
                      geometry::MatrixX3d& gradients) mutable {
    torch::AutoGradMode grad_mode(true);
    const torch::Tensor x = to_tensor(points, z.device()).requires_grad_(true);
    const torch::Tensor g = decoder->forward(x, z);
    const torch::Tensor grad = torch::autograd::grad({g.sum()}, {x})[0];
    values = to_eigen(g.detach().to(torch::kCPU).t()).col(0);
    gradients = to_matrix(grad.detach().to(torch::kCPU), 0);
  };
}

std::vector<std::vector<double>> TrainedModel::implicit_deformation_scores(
    const Eigen::MatrixXd& codes, gpu::Backend& backend, const std::vector<double>& p_cs) {
  RunState& s = state_->stage;
  if (!s.is_implicit())
    throw geometry::InputError("implicit_deformation_scores: the run is a mesh run");
  if (codes.cols() != latent_dim())
    throw geometry::InputError("implicit_deformation_scores: codes have " +
                               std::to_string(codes.cols()) + " columns, latent_dim is " +
                               std::to_string(latent_dim()));
  const ImplicitMeshOptions options = stage_mesh_options(s);
  ImplicitDecoder& decoder = s.implicit->decoder;
  std::vector<ImplicitMesh> training;
  for (std::int64_t i = 0; i < s.codes.size(0); ++i)
    training.push_back(mesh_implicit(decoder, s.codes[i], backend, options));
  const torch::Tensor z = matrix_to_tensor(codes, torch::kCPU);
  const ScoringConfig& sc = s.config.scoring;
  const auto closest = latent_neighbours(z, s.codes, sc.r_deform.top_k, false);
  const double gated = std::numeric_limits<double>::quiet_NaN();
  std::vector<std::vector<double>> scores(p_cs.size(),
                                          std::vector<double>(std::size_t(codes.rows()), gated));
  for (Eigen::Index b = 0; b < codes.rows(); ++b) {
    const ImplicitMesh target = mesh_implicit(decoder, z[b], backend, options);
    if (!target.is_sphere_like()) continue;
    // The mean over the top_k closest training shapes (1: the paper's closest shape).
    std::vector<double> sums(p_cs.size(), 0.0);
    for (const geometry::Index i : closest[std::size_t(b)]) {
      const std::vector<double> one =
          gated_implicit_scores(backend, decoder, training[std::size_t(i)], s.codes[i], target,
                                z[b], sc.r_deform, p_cs, s.config.implicit.deform_steps);
      for (std::size_t k = 0; k < p_cs.size(); ++k) sums[k] += one[k];
    }
    for (std::size_t k = 0; k < p_cs.size(); ++k)
      if (std::isfinite(sums[k]))
        scores[k][std::size_t(b)] = sums[k] / double(closest[std::size_t(b)].size());
  }
  return scores;
}

Eigen::MatrixXd TrainedModel::encode_points(const std::vector<geometry::MatrixX3d>& clouds) {
  RunState& s = state_->stage;
  if (!s.is_implicit())
    throw geometry::InputError("encode_points: the run is a mesh run; use encode");
  const ImplicitConfig& c = s.config.implicit;
  const std::int64_t needed = c.encoder_points > 0 ? c.encoder_points : c.centroids.front();
  torch::NoGradGuard no_grad;
  Eigen::MatrixXd codes(static_cast<Eigen::Index>(clouds.size()), latent_dim());
  for (std::size_t i = 0; i < clouds.size(); ++i) {
    if (clouds[i].rows() < needed || !clouds[i].allFinite())
      throw geometry::InputError("encode_points: cloud " + std::to_string(i) + " has " +
                                 std::to_string(clouds[i].rows()) +
                                 " points (or non-finite ones); the run's encoder needs at least " +
                                 std::to_string(needed) + " finite points");
    // One cloud at a time: clouds may differ in size (the encoder sees the first
    // encoder_points, or all).
    codes.row(static_cast<Eigen::Index>(i)) =
        to_eigen(s.implicit->encode(to_tensor(clouds[i], s.device)).to(torch::kCPU)).row(0);
  }
  return codes;
}

Eigen::MatrixXd TrainedModel::training_codes() const {
  return to_eigen(state_->stage.codes);
}

void TrainedModel::set_grid_levels(int levels) {
  if (levels < 0 || levels > 8)
    throw geometry::InputError("set_grid_levels: " + std::to_string(levels) +
                               " halvings; expected 0 to 8 (as implicit.grid_levels)");
  state_->stage.config.implicit.grid_levels = levels;
}

const Config& TrainedModel::config() const {
  return state_->stage.config;
}

const std::vector<std::int64_t>& TrainedModel::train_indices() const {
  return state_->stage.train_indices;
}

std::vector<geometry::MatrixX3d> TrainedModel::interpolate(const geometry::MatrixX3d& a,
                                                           const geometry::MatrixX3d& b,
                                                           int steps) {
  require_mesh_run(state_->stage, "interpolate");
  if (steps < 2)
    throw geometry::InputError("interpolate: --steps is " + std::to_string(steps) +
                               ", expected at least 2 (both end shapes are included)");
  const Eigen::MatrixXd ends = encode({a, b});
  Eigen::MatrixXd codes(steps, ends.cols());
  for (int i = 0; i < steps; ++i) {
    const double t = double(i) / (steps - 1);
    codes.row(i) = (1.0 - t) * ends.row(0) + t * ends.row(1);
  }
  return decode(codes);
}

TrainedModel::Reconstruction TrainedModel::reconstruct(const geometry::MatrixX3d& shape) {
  require_mesh_run(state_->stage, "reconstruct");
  Reconstruction result;
  result.V = decode(encode({shape})).front();
  result.vertex_error = (result.V - shape).rowwise().norm();
  return result;
}

// ARAPReg's e_r protocol: the decoder is frozen and only the codes move. Gradients are taken
// with respect to the codes alone (torch::autograd::grad), so the decoder's parameters and their
// .grad stay untouched; the modules stay in eval mode. Each shape keeps its best code seen, so
// the result is never worse than the encoder's on the objective.
Eigen::MatrixXd TrainedModel::optimize_codes(const std::vector<geometry::MatrixX3d>& shapes,
                                             int iterations, double lr) {
  if (iterations < 0 || !(lr > 0))
    throw geometry::InputError("optimize_codes: iterations " + std::to_string(iterations) +
                               " and rate " + std::to_string(lr) +
                               ", expected iterations >= 0 and rate > 0");
  require_mesh_run(state_->stage, "optimize_codes");
  const Eigen::MatrixXd init = encode(shapes);
  if (iterations == 0 || shapes.empty()) return init;
  RunState& s = state_->stage;
  torch::AutoGradMode grad_mode(true);
  Eigen::MatrixXd result = init;
  constexpr std::size_t kChunk = 64;  // shapes per batch: bounds the decoder's activations
  for (std::size_t begin = 0; begin < shapes.size(); begin += kChunk) {
    const std::size_t end = std::min(shapes.size(), begin + kChunk);
    const auto rows = static_cast<Eigen::Index>(end - begin);
    std::vector<torch::Tensor> parts;
    for (std::size_t i = begin; i < end; ++i) parts.push_back(to_tensor(shapes[i], s.device));
    const torch::Tensor target = torch::cat(parts);
    torch::Tensor z =
        matrix_to_tensor(init.middleRows(static_cast<Eigen::Index>(begin), rows), s.device)
            .requires_grad_(true);
    torch::optim::Adam optimizer({z}, torch::optim::AdamOptions(lr));
    torch::Tensor best = z.detach().clone();
    torch::Tensor best_loss = torch::full({rows}, std::numeric_limits<float>::infinity(),
                                          torch::TensorOptions().device(s.device));
    for (int it = 0; it <= iterations; ++it) {
      // Per shape: mean over vertices of the squared distance.
      const torch::Tensor loss = (s.autoencoder->decode(z) - target).pow(2).sum(-1).mean(-1);
      {
        torch::NoGradGuard no_grad;
        const torch::Tensor better = loss.detach() < best_loss;
        best_loss = torch::where(better, loss.detach(), best_loss);
        best = torch::where(better.unsqueeze(1), z.detach(), best);
      }
      if (it == iterations) break;  // the last evaluation only scores the final step
      // Summed over shapes: each code's gradient is that of its own shape's loss.
      z.mutable_grad() = torch::autograd::grad({loss.sum()}, {z})[0];
      optimizer.step();
    }
    result.middleRows(static_cast<Eigen::Index>(begin), rows) = to_eigen(best.to(torch::kCPU));
  }
  return result;
}

}  // namespace arapd::learn
