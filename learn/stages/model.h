#pragma once
// A trained run, loaded for use (`arapd-sample`, `arapd-eval`): the autoencoder and the EMA
// denoiser of a checkpoint of RUN with the run's config. No LibTorch in this header.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "geometry/body/fit_body_model.h"
#include "geometry/core/types.h"
#include "gpu/backend.h"
#include "learn/common/config.h"

namespace arapd::learn {

struct Placement;  // learn/common/placement.h

class TrainedModel {
 public:
  // Loads RUN (config.toml and a checkpoint). checkpoint: "" = the run's result
  // (checkpoints/final.pt of a finished `--stage all` run, else checkpoints/stage1.pt), or the
  // name of a file in RUN/checkpoints without ".pt" ("stage1", "round_03", ...). The networks
  // run where decide_placement(gpu_backend) puts them (learn/common/placement.h). Throws
  // geometry::InputError naming the file when the run is incomplete or unreadable.
  static TrainedModel load(const std::string& run_dir,
                           gpu::BackendKind gpu_backend = gpu::BackendKind::kCpu,
                           const std::string& checkpoint = "");
  // What load() checks before reading anything: RUN/config.toml exists and the checkpoint
  // (chosen as load() does) exists. Returns the checkpoint's path; throws InputError as load().
  static std::string check_run(const std::string& run_dir, const std::string& checkpoint = "");
  // The same with the placement already decided (its network device is used).
  static TrainedModel load(const std::string& run_dir, const Placement& placement,
                           const std::string& checkpoint = "");

  TrainedModel(TrainedModel&&) noexcept;
  TrainedModel& operator=(TrainedModel&&) noexcept;
  ~TrainedModel();

  // Whether the run is of the implicit path (autoencoder.architecture = "implicit"; a points
  // dataset). Then decode_surfaces and encode_points serve, and the mesh path's template_mesh,
  // num_vertices, decode, encode, interpolate, reconstruct and optimize_codes throw InputError
  // saying so.
  bool is_implicit() const;

  // The template (level 0 of the hierarchy): its faces are every decoded shape's faces.
  const geometry::TriMesh& template_mesh() const;
  int latent_dim() const;
  std::int64_t num_vertices() const;
  // The data folder the run trained on (run.json).
  const std::string& data_dir() const;
  // The checkpoint file loaded, and why when it is not the one asked for (the run's result is
  // stage1.pt when final.pt is absent: "final.pt absent: Stage I only"); "" otherwise.
  const std::string& checkpoint_path() const;
  const std::string& checkpoint_note() const;
  // Where the loaded checkpoint stands in training (what arapd-eval records as its provenance):
  // the phase ("done": Stage I finished; "finished": every round), the rounds completed, the
  // epoch inside the phase and the optimizer steps so far.
  struct Provenance {
    std::string phase;
    int round = 0;
    int epoch = 0;
    std::int64_t step = 0;
  };
  Provenance provenance() const;

  // `count` latent codes (count by d) from the run's generator, seeded: the EMA denoiser through
  // EDM's Heun sampler (or rectified flow's Euler steps), or N(0, I) for the ARAPReg baseline's
  // "prior"; sampler_steps > 0 overrides the config's step count.
  Eigen::MatrixXd sample_codes(std::int64_t count, std::uint64_t seed, int sampler_steps = 0);
  // Codes (count by d) -> shapes (n by 3 each, the data's units).
  std::vector<geometry::MatrixX3d> decode(const Eigen::MatrixXd& codes);
  // Shapes (n by 3 each) -> codes (count by d). Throws InputError when a shape's vertex count
  // is not the template's.
  Eigen::MatrixXd encode(const std::vector<geometry::MatrixX3d>& shapes);
  // The training codes p_data (S_train by d) stored in the checkpoint.
  Eigen::MatrixXd training_codes() const;
  // The run's config (config.toml): e.g. scoring.r_deform, the r_deform options of Stage III.
  const Config& config() const;
  // The dataset indices of the training shapes (split.json "train" at training time), in the
  // order of training_codes' rows.
  const std::vector<std::int64_t>& train_indices() const;

  // Implicit runs: the surface {g(x, z) = 0} of each code (count by d), meshed coarse to fine
  // over the run's box at the config's implicit.grid_coarse / grid_levels, marching cubes on
  // `backend` (learn/implicit/implicit_mesh.h), with its topology.
  struct Surface {
    geometry::TriMesh mesh;  // empty when g does not cross zero in the box
    int components = 0;      // connected components
    bool closed = false;     // every component a closed oriented 2-manifold
    std::vector<int> genus;  // per component (-1 where not closed)
    // Components removed by implicit.min_component_fraction (not counted above).
    int dropped_components = 0;
    std::int64_t evaluations = 0;  // decoder evaluations spent, and the dense grid's count
    std::int64_t dense_samples = 0;
    double seconds = 0.0;
    // One closed component of genus 0 (ImplicitMesh::is_sphere_like).
    bool is_sphere_like() const {
      return components == 1 && closed && genus.size() == 1 && genus[0] == 0;
    }
  };
  std::vector<Surface> decode_surfaces(const Eigen::MatrixXd& codes, gpu::Backend& backend);
  // Implicit runs: decode_surfaces meshes with `levels` halvings of the coarse step from now
  // on instead of the config's implicit.grid_levels (e.g. 4: 257^3 for an evaluation).
  void set_grid_levels(int levels);
  // Implicit runs: g(., z) of one code (d) as a function of points, values and gradients in x
  // (for fitting the body model to the surface, geometry/body/fit_body_model.h). The function
  // refers to this model: it must not outlive it.
  geometry::ImplicitFunction implicit_function(const Eigen::VectorXd& code);
  // Implicit runs: Stage III's r_deform of codes (count by d; learn/implicit/implicit_scoring.h,
  // the run's scoring and stage-grid options): each code meshed, the closest training code's
  // mesh carried onto it, scored once per percentile in p_cs (result[k][i]: p_cs[k], code i).
  // NaN where the genus gate or the path leaves a code out (Stage III's w = 0).
  std::vector<std::vector<double>> implicit_deformation_scores(const Eigen::MatrixXd& codes,
                                                               gpu::Backend& backend,
                                                               const std::vector<double>& p_cs);
  // Implicit runs: point clouds (each at least the encoder's points, the data's units and
  // frame) -> codes (count by d). Throws InputError naming the cloud that is too small.
  Eigen::MatrixXd encode_points(const std::vector<geometry::MatrixX3d>& clouds);

  // Latent optimization with the decoder frozen (ARAPReg's e_r protocol): starting from the
  // encoder's codes, `iterations` Adam steps (learning rate lr, latent units) on the mean
  // per-vertex squared distance between decode(z) and each shape. Returns count by d codes.
  Eigen::MatrixXd optimize_codes(const std::vector<geometry::MatrixX3d>& shapes, int iterations,
                                 double lr = 1e-2);

  // Interpolation in latent space: encode a and b, decode (1 - t) z_a + t z_b at `steps`
  // evenly spaced t in [0, 1] (both ends included; steps >= 2).
  std::vector<geometry::MatrixX3d> interpolate(const geometry::MatrixX3d& a,
                                               const geometry::MatrixX3d& b, int steps);

  // Encode-decode of one shape and the Euclidean distance of every vertex to its
  // reconstruction (n values, the data's units).
  struct Reconstruction {
    geometry::MatrixX3d V;         // n by 3 decoded shape
    Eigen::VectorXd vertex_error;  // n distances ||V_i - input_i||
  };
  Reconstruction reconstruct(const geometry::MatrixX3d& shape);

 private:
  struct State;
  explicit TrainedModel(std::unique_ptr<State> state);
  std::unique_ptr<State> state_;
};

}  // namespace arapd::learn
