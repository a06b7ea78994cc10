#pragma once
// Training configuration (DESIGN.md section 6: TOML, one documented field per line). Every
// hyper-parameter of a run lives here; the shipped files are configs/tiny.toml (tests, seconds),
// configs/demo.toml (this 2-core machine, minutes) and configs/paper.toml (paper scale, a GPU;
// paper appendix "Hyper Parameters of ARAPDiffusion").
//
// File layout (all sections and fields optional; a missing field keeps the default below):
//
//   [run]          seed, checkpoint_every, threads
//   [autoencoder]  architecture, latent_dim, channels, pooling, cheb_k, mlp_hidden, loss,
//                  epochs, batch_size, lr, lr_decay, lr_decay_every, weight_decay
//   [autoencoder]  ... variational, kl_weight, kernel, arap_weight, arap_samples, arap_epochs
//   [diffusion]    generator, architecture, tokens, width, depth, heads, ff_width, mlp_hidden,
//                  mlp_layers, epochs, repeats, batch_size, lr, ema_decay, p_mean, p_std,
//                  sigma_min, sigma_max, rho, steps, s_churn, s_tmin, s_tmax, s_noise
//   [stages]       rounds, autoencoder_epochs, diffusion_epochs, decoder_regularizer,
//                  latent_weighting, eval_samples, eval_fits
//   [regularizer]  weight, samples_per_step, samples_per_epoch, directions, fd_step, delta, lr,
//                  sampler_steps
//   [scoring]      p_c, fit, top_k, synthetic_factor, sigma0_factor, synthetic_weight,
//                  eta_factor, sampler_steps
//   [implicit]     centroids, radii, neighbours, level_widths, global_width, encoder_points,
//                  decoder_width, decoder_layers, decoder_skip, surface_points, far_samples,
//                  near_sigma, eikonal_weight, normal_weight, loss, sald_gradient_weight,
//                  box_padding, grid_coarse,
//                  grid_levels, stage_grid_levels, deform_steps  (read by autoencoder.architecture
//                  = "implicit" only; mesh configs leave the section out)
//
// The paper's ablations and baseline are settings of these fields (docs/training.md):
//   NoReg      stages.rounds = 0 (Stage I only: plain AE + latent diffusion)
//   NoDeReg    stages.decoder_regularizer = false (Stage II skipped: the decoder stays fixed)
//   NoLaReg    stages.latent_weighting = false (Stage III trains on p_data only)
//   AlterDiff  diffusion.generator = "rectified_flow"
//   ARAPReg    autoencoder.variational = true, diffusion.generator = "prior",
//              stages.latent_weighting = false (VAE, l_reg on z ~ N(0, I), prior sampling)
//   SALD       (implicit) autoencoder.variational = true, implicit.loss = "sald", prior
//              sampling, no rounds
//   GenCorres  (implicit) SALD plus arap_weight, arap_epochs: ARAPReg's l_reg through the
//              implicit regularizer on prior codes in the last epochs (learn/common/variant.h)
//
// An unknown section or field, a value of the wrong type, or a value out of range is an error
// (geometry::InputError naming the file, the field and what was expected); so is a latent_dim
// the diffusion tokens do not divide, or channels/pooling lists of different lengths.

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "geometry/kernels/r_deform.h"

namespace arapd::learn {

enum class AutoencoderArchitecture {
  kChebyshev,  // "chebyshev": ARAPReg/COMA Chebyshev convolutions with mesh pooling
  kMlp,        // "mlp": fully connected encoder/decoder on the flattened vertices (tests)
  // "implicit": the implicit path for point collections (kind "points"): a PointNet++ encoder
  // and the implicit decoder g(x, z), as configured in [implicit] (learn/implicit/).
  kImplicit,
};

// How the Chebyshev architecture's convolutions and poolings run (same parameters, same
// checkpoints; results agree to float rounding, tests/learn/mesh/cheb_conv_test.cpp).
enum class AutoencoderKernel {
  kFused,  // "fused": hand-written forward and backward per convolution (learn/mesh/cheb_conv.h),
           // CPU only (other devices run the reference)
  kReference,  // "reference": LibTorch ops (ChebConvImpl::forward, SparseOperator products)
};

enum class ReconstructionLoss {
  kL1,  // "l1": mean over vertices and coordinates of |x - y| (COMA / ARAPReg)
  kL2,  // "l2": mean over vertices of the squared Euclidean distance ||x_i - y_i||^2 (paper
        // section "Stage I": cumulative squared L2 of the vertices, averaged)
};

enum class DenoiserArchitecture {
  kTransformer,  // "transformer": Diffusion-SDF style latent tokens + noise token, attention blocks
  kMlp,          // "mlp": residual MLP on the whole latent with the noise embedding added (tests)
};

struct RunConfig {
  std::uint64_t seed = 1;    // seeds weight init, batching, noise; same seed => same run
  int checkpoint_every = 0;  // epochs between checkpoints inside a stage; 0 = end of stages only
  int threads = 0;           // LibTorch intra-op threads; 0 = the hardware thread count
};

struct AutoencoderConfig {
  AutoencoderArchitecture architecture = AutoencoderArchitecture::kChebyshev;
  int latent_dim = 64;                           // d, dimension of the latent code z (>= 1)
  std::vector<int> channels = {32, 32, 32, 64};  // encoder output channels per level (>= 1 each)
  std::vector<int> pooling = {4, 4, 4, 4};       // vertex reduction factor after each level (>= 1)
  int cheb_k = 6;                                // Chebyshev polynomial order K (>= 1)
  int mlp_hidden = 256;                          // hidden width of the "mlp" architecture (>= 1)
  ReconstructionLoss loss = ReconstructionLoss::kL1;  // per-vertex reconstruction loss
  int epochs = 200;                                   // passes over the training shapes (>= 0)
  int batch_size = 16;                                // shapes per step (>= 1)
  double lr = 1e-3;                                   // Adam learning rate (> 0)
  double lr_decay = 0.99;                             // step decay factor, in (0, 1]
  int lr_decay_every = 1;                             // epochs between decays (>= 1)
  double weight_decay = 0.0;                          // Adam L2 weight decay (>= 0)
  // The VAE of the ARAPReg baseline (mesh) and of SALD and GenCorres (implicit): mean and
  // log-variance heads, reparameterized codes in training, the mean at inference, with
  // kl_weight * KL(q(z|S) || N(0, I)) added to the loss.
  bool variational = false;
  // Weight of the KL term per shape, summed over d (>= 0). Measured on the demo human: 1e-5
  // left the codes far from N(0, I), so prior samples decoded to garbage (e_t ~1 m); 1e-3 gives
  // plausible prior samples (docs/results.md).
  double kl_weight = 1e-3;
  AutoencoderKernel kernel = AutoencoderKernel::kFused;  // convolution implementation (above)
  // ARAPReg baseline (Huang et al. 2021; paper eq. Eq:ARAPReg:Training:Loss): Stage I adds
  // arap_weight * E_{z ~ N(0, I)} sum_i sqrt(lambda_i(J^T Hbar J)) on arap_samples prior codes
  // per step, throughout training (learn/mesh/arap_regularizer.h arapreg_regularizer; J along
  // regularizer.directions random directions, step regularizer.fd_step in the prior's unit
  // scale). 0 = no such term (every variant but ARAPReg) (>= 0).
  double arap_weight = 0.0;
  int arap_samples = 4;  // prior codes per step in that term (>= 1)
  // The term is on in the last arap_epochs epochs of Stage I only; 0 = in every epoch (the
  // mesh ARAPReg baseline). The GenCorres baseline of the implicit path (--variant GenCorres)
  // trains its VAE first and then fine-tunes with the term, as GenCorres does, on the epochs
  // the rounds would have used (each of its steps meshes arap_samples codes) (>= 0).
  int arap_epochs = 0;
};

// What generates latent codes.
enum class Generator {
  kEdm,            // "edm": EDM latent diffusion (the method)
  kRectifiedFlow,  // "rectified_flow": rectified flow, same backbone (ablation AlterDiff)
  kPrior,          // "prior": z ~ N(0, I), no latent model (ARAPReg baseline; needs variational)
};

struct DiffusionConfig {
  Generator generator = Generator::kEdm;
  DenoiserArchitecture architecture = DenoiserArchitecture::kTransformer;
  int tokens = 8;            // latent split into this many tokens; must divide latent_dim (>= 1)
  int width = 256;           // token width of the transformer (>= 1, divisible by heads)
  int depth = 6;             // attention blocks (>= 1)
  int heads = 4;             // attention heads (>= 1)
  int ff_width = 512;        // hidden width of each block's MLP (>= 1)
  int mlp_hidden = 256;      // hidden width of the "mlp" denoiser (>= 1)
  int mlp_layers = 4;        // residual layers of the "mlp" denoiser (>= 1)
  int epochs = 200;          // latent diffusion epochs (>= 0)
  int repeats = 1;           // passes over p_data per epoch (>= 1): small sets need more steps
  int batch_size = 64;       // latent codes per step (>= 1)
  double lr = 1e-4;          // Adam learning rate (> 0)
  double ema_decay = 0.999;  // EMA of the denoiser weights per step, in [0, 1)
  // EDM (Karras et al. 2022) constants, given for sigma_data = 0.5 as in the EDM paper; the run
  // scales sigma_min, sigma_max and exp(p_mean) by sigma_data / 0.5 once sigma_data is measured
  // from the training codes (DESIGN.md section 2).
  double p_mean = -1.2;      // mean of ln(sigma) in training
  double p_std = 1.2;        // std of ln(sigma) in training (> 0)
  double sigma_min = 0.002;  // smallest sampling noise level (> 0)
  double sigma_max = 80.0;   // largest sampling noise level (> sigma_min)
  double rho = 7.0;          // time-step exponent of the sampling schedule (> 0)
  int steps = 18;            // Heun sampling steps (>= 1)
  double s_churn = 0.0;      // stochastic churn (>= 0; 0 = deterministic sampler)
  double s_tmin = 0.0;       // churn only for sigma in [s_tmin, s_tmax] (>= 0), scaled as sigma_min
  double s_tmax = 1e30;      // (>= s_tmin), scaled as sigma_max
  double s_noise = 1.0;      // noise inflation of churn (> 0)
};

// What the sampled (EMA) denoiser is at the start of each Stage III (issue 16 item 4).
enum class EmaPolicy {
  // "carry": the EMA of Stage I runs on through the rounds at diffusion.ema_decay (after a
  // round of a few hundred steps at 0.999 most of its weight is still Stage I's).
  kCarry,
  // "restart": each Stage III re-seeds the EMA with the live denoiser and averages at
  // min(ema_decay, 1 - 10 / S) for a stage of S steps, so it follows the stage it samples for.
  kRestart,
};

// The alternation after Stage I (paper appendix "Hyper Parameters": 10 rounds of 50 AE + 100 LD
// epochs).
struct StagesConfig {
  int rounds = 10;              // K rounds of (Stage II, Stage III) (>= 0; 0 = NoReg)
  int autoencoder_epochs = 50;  // Stage II epochs per round (>= 0)
  int diffusion_epochs = 100;   // Stage III epochs per round (>= 0)
  // Stage II l_reg on p_sync (false = NoDeReg: Stage II keeps its epochs, reconstruction only,
  // so the decoder trains as long as in every other variant).
  bool decoder_regularizer = true;
  bool latent_weighting = true;       // Stage III weighted p_sync term (false = NoLaReg)
  EmaPolicy ema = EmaPolicy::kCarry;  // the EMA at each Stage III: "carry" or "restart" (above)
  // The paper's convergence plot: after every round, d_W between this many sampled shapes and
  // the training shapes, and e_t over the first eval_fits of them (datasets with a body
  // model), logged as estimates (>= 0; 0 = not measured). Drawn from their own seeded stream,
  // so they do not change the training.
  int eval_samples = 0;
  int eval_fits = 0;
};

// Stage II: reconstruction + weight * E_{z ~ p_sync} l_reg(m(z)) (paper eq. Eq:AE:Finetuning).
struct RegularizerConfig {
  // Weight of the l_reg term against the reconstruction (>= 0). The paper writes the sum
  // unweighted; against the l1 loss in metres, 1.0 doubled the demo's reconstruction error in
  // one round while 1e-3 lowered l_reg and kept it (docs/training.md).
  double weight = 1e-3;
  int samples_per_step = 150;     // p_sync codes in each step's l_reg mean (>= 1)
  int samples_per_epoch = 12800;  // p_sync codes drawn per epoch, steps pick from them (>= 1)
  int directions = 0;             // k random latent directions for J (0 = all d) (>= 0)
  double fd_step = 0.01;          // forward-difference step, in units of sigma_data (> 0)
  double delta = 1e-10;           // E = J^T J + delta I, relative to trace(J^T J) / d (> 0)
  double lr = 1e-4;               // Adam learning rate of the fine-tuning (> 0)
  int sampler_steps = 18;         // Heun (or Euler) steps for drawing p_sync (>= 1)
};

// Stage III: scores, weights and the weighted synthetic term (paper eq. Eq:DM:Loss2).
struct ScoringConfig {
  // r_deform's options (geometry/kernels/r_deform.h; paper section "Stage III" and its appendix
  // variants), read from three fields of [scoring]:
  //   p_c    r_deform.p_c: percentile of the per-vertex residuals, in [0, 100] (80)
  //   fit    r_deform.mode: "rigid", "similarity" or "affine" per-vertex map ("rigid")
  //   top_k  r_deform.top_k: mean r_deform over the top_k closest training shapes (>= 1; 1)
  geometry::RDeformOptions r_deform;
  int synthetic_factor = 4;  // synthetic p_sync codes per epoch = factor * N training codes (>= 0)
  double sigma0_factor = 0.5;  // sigma_0 = factor * mean nearest-neighbour code distance (> 0)
  // Factor mu on the weighted synthetic term of eq. Eq:DM:Loss2 (the paper: 1, an unweighted
  // sum) (>= 0). Below 1 the synthetic codes pull the latent model less (issue 16 diagnosis).
  double synthetic_weight = 1.0;
  // eta = eta_factor * the median r_deform of the training codes (the paper: 1) (> 0); below 1
  // the weights w(z) = exp(-r^2 / (2 eta^2)) are sharper (fewer synthetic codes count).
  double eta_factor = 1.0;
  int sampler_steps = 18;  // sampler steps for drawing p_sync (>= 1)
};

// The implicit path (autoencoder.architecture = "implicit"; paper section "Stage I:
// Pretraining": PointNet++ as the shape encoder, the GenCorres implicit decoder, the squared
// algebraic distance). The defaults are the paper's sizes (PointNet++ SSG of Qi et al. 2017,
// GenCorres' 8 x 512 decoder); distances are in the data's units (metres for the built-in
// families). Shared with the mesh path: autoencoder.latent_dim, epochs, batch_size, lr,
// lr_decay, lr_decay_every, weight_decay, and all of [diffusion].
// The data term of implicit decoders.
enum class ImplicitLoss {
  // "igr": the squared algebraic distance g(p, z)^2 of surface points with IGR's eikonal and
  // normal terms (the method, paper section "Stage I: Pretraining").
  kIgr,
  // "sald": SALD's sign-agnostic loss (Atzmon and Lipman 2021, the SALD baseline of Table 2
  // and GenCorres' data term): | |g(x, z)| - h(x) | + sald_gradient_weight * min(|grad g -
  // grad h|_1, |grad g + grad h|_1) at the near and far samples, h the unsigned distance to
  // the shape's cloud (learn/implicit/implicit_decoder.h sald_loss).
  kSald,
};

struct ImplicitConfig {
  // Set-abstraction levels of the encoder (learn/implicit/pointnet2.h), one entry per level in
  // each list (equal lengths, >= 1 level): farthest-point centroids (>= 1, non-increasing),
  // ball radius (> 0), points per ball (>= 1), and the width w of the level's shared MLP
  // [w/2, w/2, w] (>= 2).
  std::vector<int> centroids = {512, 128};
  std::vector<double> radii = {0.2, 0.4};
  std::vector<int> neighbours = {32, 64};
  std::vector<int> level_widths = {128, 256};
  int global_width = 1024;  // the group-all level's MLP [w/4, w/2, w] (>= 4)
  // Points of each cloud the encoder sees: its first encoder_points (the collection's samples
  // are independent, so these are a uniform subset); 0 = all (>= 0; >= centroids[0] otherwise).
  int encoder_points = 0;
  int decoder_width = 512;  // hidden width of g (GenCorres: 512) (>= 1)
  int decoder_layers = 8;   // hidden layers of g (GenCorres: 8) (>= 1)
  int decoder_skip = 4;     // hidden layer that gets [x, z] again (0 = none; < decoder_layers)
  // Per shape and step: surface points drawn (with replacement) from its cloud for g^2 and the
  // normal term, each with one Gaussian neighbour of std near_sigma, and far_samples points
  // uniform in the box, for the eikonal term (IGR's sampling) (>= 1, >= 0, > 0).
  int surface_points = 2048;
  int far_samples = 512;
  double near_sigma = 0.02;
  // IGR's data term weight on the squared algebraic distance mean g^2 (loss = "igr"; >= 0).
  // 1 is the plain sum; a surface error of e costs only e^2, so a few millimetres are almost
  // free beside the normal term: configs weight it up (docs/training.md "Implicit loss weights").
  double surface_weight = 1.0;
  double eikonal_weight = 0.1;  // IGR's lambda on (|grad g| - 1)^2 (>= 0)
  double normal_weight = 1.0;   // IGR's tau on |grad g - n|^2, where the data has normals (>= 0)
  // Weight of the near samples' squared signed distance error (g(x) - n_q . (x - q))^2, q the
  // nearest cloud point (unsigned |x - q| without normals): an explicit off-surface target that
  // IGR does not have (loss = "igr"; 0 = plain IGR; >= 0; docs/training.md).
  double distance_weight = 0.0;
  ImplicitLoss loss = ImplicitLoss::kIgr;  // the data term (above)
  double sald_gradient_weight = 1.0;       // SALD's lambda on the derivative term (SALD: 1) (>= 0)
  // The box of the far samples and of meshing: the training points' bounding box grown on
  // every side by box_padding times its largest side (>= 0).
  double box_padding = 0.1;
  // Meshing (learn/implicit/implicit_mesh.h): grid_coarse samples per axis, grid_levels
  // halvings: an effective (grid_coarse - 1) * 2^grid_levels + 1 grid (>= 2, >= 0).
  int grid_coarse = 17;
  int grid_levels = 3;
  // Meshing: components with less than this fraction of the largest component's area are
  // removed (floaters of the learned function; learn/implicit/implicit_mesh.h) (in [0, 1)).
  double min_component_fraction = 0.0;
  // Stages II and III mesh every p_sync and training code (issue 19) on the grid of
  // stage_grid_levels halvings (0..8; with grid_coarse 17: 3 = 129^3 as the evaluation's, 2 =
  // 65^3, ~2-4k vertices on a body, implicit-demo's).
  int stage_grid_levels = 3;
  // Stage III: intermediate shapes of GenCorres' path from the closest training shape to a
  // synthetic one (paper section "Stage III", "Implicit generative model": 10), >= 1.
  int deform_steps = 10;
};

// Conditional generation (paper section "Conditional Generation", eq. Eq:DM:Loss3): with the
// decoder of a finished run fixed, a conditional denoiser D(z + n; sigma, c) is trained on the
// run's training codes, the condition c a partial view of the shape encoded into tokens
// (learn/conditional/condition_encoder.h), then `rounds` rounds that draw p_sync^c from the
// current conditional model and train on the data term plus mu times the w-weighted synthetic
// term (sigma <= sigma_0). The denoiser's size, batch, learning rate, EMA decay, sampler and
// repeats are [diffusion]'s; the scores and eta are [scoring]'s. Read by `arapd-train --stage
// conditional` only; implicit configs leave the section out.
struct ConditionalConfig {
  // Partial views per training shape (>= 1): each the front-facing side of the shape from a
  // random direction (geometry/collection/point_collection.h sample_partial_view), with
  // view_points points (>= 16) and Gaussian noise of std view_noise per coordinate (data
  // units, >= 0).
  int views = 8;
  int view_points = 512;
  double view_noise = 0.002;
  // The condition encoder: `tokens` farthest-point centroids of the view (>= 1, <=
  // view_points), each a token from the `neighbours` (>= 1) nearest points within `radius`
  // (data units, > 0) through a shared MLP of width `width` (>= 2), plus one global token.
  int tokens = 16;
  double radius = 0.2;
  int neighbours = 32;
  int width = 128;
  int epochs = 100;       // conditional diffusion epochs on p_data before the rounds (>= 0)
  int rounds = 2;         // rounds of (draw p_sync^c, round_epochs epochs of eq. Loss3) (>= 0)
  int round_epochs = 20;  // epochs per round (>= 0)
  // The weighted p_sync^c term (false: the rounds train on p_data only, the NoLaReg-style
  // ablation with the same epochs).
  bool latent_weighting = true;
  int synthetic_factor = 1;       // codes in p_sync^c per round = factor * N training codes (>= 0)
  double synthetic_weight = 1.0;  // mu of eq. Eq:DM:Loss3 (>= 0)
};

struct Config {
  RunConfig run;
  AutoencoderConfig autoencoder;
  DiffusionConfig diffusion;
  StagesConfig stages;
  RegularizerConfig regularizer;
  ScoringConfig scoring;
  ImplicitConfig implicit;
  ConditionalConfig conditional;
};

// Parses TOML text. `source` names the text in errors (a path, or "<string>").
// Throws geometry::InputError on a syntax error (with line and column), an unknown section or
// field, a wrong type, or an out-of-range value.
// `overrides` are "section.field=value" assignments (value in TOML syntax, e.g.
// "stages.rounds=0", "diffusion.generator=\"prior\"" or "diffusion.generator=prior": a bare word
// that is not a TOML value is taken as a string), applied over the text before checking; errors
// in them name the override.
Config parse_config(std::string_view toml_text, const std::string& source = "<string>",
                    const std::vector<std::string>& overrides = {});

// Reads and parses a TOML file; an unreadable file is an InputError naming it.
Config read_config(const std::string& path, const std::vector<std::string>& overrides = {});

// The configuration as TOML text with every field, which parse_config reads back to an equal
// Config (doubles printed exactly).
std::string to_toml(const Config& config);

bool operator==(const Config& a, const Config& b);
inline bool operator!=(const Config& a, const Config& b) {
  return !(a == b);
}

}  // namespace arapd::learn
