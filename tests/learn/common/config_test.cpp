// Tests of learn/config: round trips, the shipped configs, and that every kind of bad config is an
// InputError naming the source, the field and what was expected (DESIGN.md section 7).
//
// Needs the compile definition ARAPD_SOURCE_DIR, the repository root as a string literal, to find
// configs/*.toml.
#include "learn/common/config.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <unistd.h>

#include "geometry/core/error.h"

#ifndef ARAPD_SOURCE_DIR
#error "config_test needs ARAPD_SOURCE_DIR (the repository root) to find configs/*.toml"
#endif

namespace arapd::learn {

// Failed comparisons print the config as TOML rather than as bytes (GoogleTest finds this by ADL).
void PrintTo(const Config& c, std::ostream* os) {
  *os << "\n" << to_toml(c);
}

namespace {

using geometry::InputError;

// The message of the InputError that parsing `text` throws, or a failure if none is thrown.
std::string error_of(const std::string& text, const std::string& source = "test.toml") {
  try {
    parse_config(text, source);
  } catch (const InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no InputError for:\n" << text;
  return "";
}

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// "section.field" for every `field = value` line, following [section] headers; a light reading
// that needs no TOML parser, enough for files laid out one field per line.
std::set<std::string> field_keys(const std::string& text) {
  std::set<std::string> keys;
  std::istringstream lines(text);
  std::string line, section;
  while (std::getline(lines, line)) {
    if (line.empty() || line[0] == '#') continue;
    if (line[0] == '[') {
      section = line.substr(1, line.find(']') - 1);
      continue;
    }
    const std::size_t eq = line.find(" =");
    if (eq != std::string::npos) keys.insert(section + "." + line.substr(0, eq));
  }
  return keys;
}

TEST(Config, EmptyTextGivesDefaults) {
  EXPECT_EQ(parse_config(""), Config{});
}

TEST(Config, DefaultsRoundTrip) {
  const Config defaults;
  EXPECT_EQ(parse_config(to_toml(defaults)), defaults);
}

TEST(Config, AwkwardValuesRoundTripExactly) {
  Config c;
  c.run.seed = (std::uint64_t(1) << 62) + 12345;
  c.autoencoder.architecture = AutoencoderArchitecture::kMlp;
  c.autoencoder.loss = ReconstructionLoss::kL2;
  c.autoencoder.channels = {7};
  c.autoencoder.pooling = {1};
  c.autoencoder.lr = 0.1 + 0.2;  // 0.30000000000000004: needs all 17 digits
  c.autoencoder.weight_decay = 1e-300;
  c.diffusion.architecture = DenoiserArchitecture::kMlp;
  c.diffusion.p_mean = 3.0;  // integral: must be written as a float
  c.diffusion.sigma_max = 123456789.0;
  c.diffusion.s_tmax = 1e30;
  c.diffusion.s_tmin = 5e-324;  // the smallest subnormal
  const std::string text = to_toml(c);
  EXPECT_EQ(parse_config(text), c) << text;
  EXPECT_NE(text.find("p_mean = 3.0\n"), std::string::npos) << text;
  EXPECT_NE(text.find("s_tmax = 1e+30\n"), std::string::npos) << text;
}

TEST(Config, EqualityComparesEveryField) {
  const std::vector<std::function<void(Config&)>> changes = {
      [](Config& c) { c.run.seed = 2; },
      [](Config& c) { c.run.checkpoint_every = 3; },
      [](Config& c) { c.run.threads = 2; },
      [](Config& c) { c.autoencoder.architecture = AutoencoderArchitecture::kMlp; },
      [](Config& c) { c.autoencoder.latent_dim = 32; },
      [](Config& c) {
        c.autoencoder.channels = {32, 32, 32, 32};
      },
      [](Config& c) {
        c.autoencoder.pooling = {4, 4, 4, 2};
      },
      [](Config& c) { c.autoencoder.cheb_k = 5; },
      [](Config& c) { c.autoencoder.mlp_hidden = 128; },
      [](Config& c) { c.autoencoder.loss = ReconstructionLoss::kL2; },
      [](Config& c) { c.autoencoder.epochs = 1; },
      [](Config& c) { c.autoencoder.batch_size = 8; },
      [](Config& c) { c.autoencoder.lr = 2e-3; },
      [](Config& c) { c.autoencoder.lr_decay = 0.5; },
      [](Config& c) { c.autoencoder.lr_decay_every = 2; },
      [](Config& c) { c.autoencoder.weight_decay = 1e-5; },
      [](Config& c) { c.diffusion.architecture = DenoiserArchitecture::kMlp; },
      [](Config& c) { c.diffusion.tokens = 4; },
      [](Config& c) { c.diffusion.width = 128; },
      [](Config& c) { c.diffusion.depth = 2; },
      [](Config& c) { c.diffusion.heads = 8; },
      [](Config& c) { c.diffusion.ff_width = 64; },
      [](Config& c) { c.diffusion.mlp_hidden = 64; },
      [](Config& c) { c.diffusion.mlp_layers = 2; },
      [](Config& c) { c.diffusion.epochs = 7; },
      [](Config& c) { c.diffusion.repeats = 2; },
      [](Config& c) { c.diffusion.batch_size = 2; },
      [](Config& c) { c.diffusion.lr = 3e-4; },
      [](Config& c) { c.diffusion.ema_decay = 0.99; },
      [](Config& c) { c.diffusion.p_mean = -1.0; },
      [](Config& c) { c.diffusion.p_std = 1.0; },
      [](Config& c) { c.diffusion.sigma_min = 0.001; },
      [](Config& c) { c.diffusion.sigma_max = 40.0; },
      [](Config& c) { c.diffusion.rho = 3.0; },
      [](Config& c) { c.diffusion.steps = 10; },
      [](Config& c) { c.diffusion.s_churn = 1.0; },
      [](Config& c) { c.diffusion.s_tmin = 0.05; },
      [](Config& c) { c.diffusion.s_tmax = 50.0; },
      [](Config& c) { c.diffusion.s_noise = 1.003; },
      [](Config& c) { c.autoencoder.variational = true; },
      [](Config& c) { c.autoencoder.kl_weight = 1e-2; },
      [](Config& c) { c.autoencoder.kernel = AutoencoderKernel::kReference; },
      [](Config& c) {
        c.autoencoder.variational = true;
        c.autoencoder.arap_weight = 0.5;
      },
      [](Config& c) { c.autoencoder.arap_samples = 3; },
      [](Config& c) { c.autoencoder.arap_epochs = 2; },
      [](Config& c) { c.stages.ema = EmaPolicy::kRestart; },
      [](Config& c) { c.diffusion.generator = Generator::kRectifiedFlow; },
      [](Config& c) { c.stages.rounds = 3; },
      [](Config& c) { c.stages.autoencoder_epochs = 5; },
      [](Config& c) { c.stages.diffusion_epochs = 6; },
      [](Config& c) { c.stages.decoder_regularizer = false; },
      [](Config& c) { c.stages.latent_weighting = false; },
      [](Config& c) { c.stages.eval_samples = 8; },
      [](Config& c) {
        c.stages.eval_samples = 8;
        c.stages.eval_fits = 2;
      },
      [](Config& c) { c.regularizer.weight = 0.5; },
      [](Config& c) { c.regularizer.samples_per_step = 7; },
      [](Config& c) { c.regularizer.samples_per_epoch = 70; },
      [](Config& c) { c.regularizer.directions = 4; },
      [](Config& c) { c.regularizer.fd_step = 0.02; },
      [](Config& c) { c.regularizer.delta = 1e-8; },
      [](Config& c) { c.regularizer.lr = 3e-5; },
      [](Config& c) { c.regularizer.sampler_steps = 9; },
      [](Config& c) { c.scoring.r_deform.p_c = 70.0; },
      [](Config& c) { c.scoring.r_deform.mode = geometry::FitMode::kAffine; },
      [](Config& c) { c.scoring.r_deform.top_k = 3; },
      [](Config& c) { c.scoring.synthetic_factor = 2; },
      [](Config& c) { c.scoring.sigma0_factor = 0.25; },
      [](Config& c) { c.scoring.synthetic_weight = 0.25; },
      [](Config& c) { c.scoring.eta_factor = 0.5; },
      [](Config& c) { c.scoring.sampler_steps = 11; },
      [](Config& c) {
        c.implicit.centroids = {256, 128};
      },
      [](Config& c) {
        c.implicit.radii = {0.25, 0.4};
      },
      [](Config& c) {
        c.implicit.neighbours = {16, 64};
      },
      [](Config& c) {
        c.implicit.level_widths = {64, 256};
      },
      [](Config& c) { c.implicit.global_width = 512; },
      [](Config& c) { c.implicit.encoder_points = 1024; },
      [](Config& c) { c.implicit.decoder_width = 256; },
      [](Config& c) { c.implicit.decoder_layers = 6; },
      [](Config& c) { c.implicit.decoder_skip = 3; },
      [](Config& c) { c.implicit.surface_points = 512; },
      [](Config& c) { c.implicit.far_samples = 128; },
      [](Config& c) { c.implicit.near_sigma = 0.01; },
      [](Config& c) { c.implicit.surface_weight = 30.0; },
      [](Config& c) { c.implicit.eikonal_weight = 0.2; },
      [](Config& c) { c.implicit.normal_weight = 0.5; },
      [](Config& c) { c.implicit.distance_weight = 2.0; },
      [](Config& c) { c.implicit.loss = ImplicitLoss::kSald; },
      [](Config& c) { c.implicit.sald_gradient_weight = 0.5; },
      [](Config& c) { c.implicit.box_padding = 0.2; },
      [](Config& c) { c.implicit.grid_coarse = 9; },
      [](Config& c) { c.implicit.grid_levels = 4; },
      [](Config& c) { c.implicit.min_component_fraction = 0.01; },
      [](Config& c) { c.implicit.stage_grid_levels = 1; },
      [](Config& c) { c.implicit.deform_steps = 5; },
      [](Config& c) { c.conditional.views = 3; },
      [](Config& c) { c.conditional.view_points = 256; },
      [](Config& c) { c.conditional.view_noise = 0.0; },
      [](Config& c) { c.conditional.tokens = 8; },
      [](Config& c) { c.conditional.radius = 0.3; },
      [](Config& c) { c.conditional.neighbours = 16; },
      [](Config& c) { c.conditional.width = 64; },
      [](Config& c) { c.conditional.epochs = 7; },
      [](Config& c) { c.conditional.rounds = 5; },
      [](Config& c) { c.conditional.round_epochs = 3; },
      [](Config& c) { c.conditional.latent_weighting = false; },
      [](Config& c) { c.conditional.synthetic_factor = 2; },
      [](Config& c) { c.conditional.synthetic_weight = 0.5; },
  };
  const std::size_t field_count = field_keys(to_toml(Config{})).size();
  EXPECT_EQ(changes.size(), field_count) << "a field without a change here";
  for (std::size_t i = 0; i < changes.size(); ++i) {
    Config c;
    changes[i](c);
    EXPECT_NE(c, Config{}) << "change " << i;
    EXPECT_EQ(parse_config(to_toml(c)), c) << "change " << i;  // to_toml and parse see it too
  }
}

class ShippedConfig : public ::testing::TestWithParam<const char*> {};

TEST_P(ShippedConfig, ParsesAndDocumentsEveryField) {
  const std::string path = std::string(ARAPD_SOURCE_DIR) + "/configs/" + GetParam() + ".toml";
  const Config c = read_config(path);
  EXPECT_EQ(parse_config(to_toml(c)), c);
  const std::string text = read_text(path);
  // Mesh configs leave out [implicit] (read by the implicit architecture only); implicit configs
  // list every field, the mesh ones marked unused, except [conditional] (mesh runs only so far).
  std::set<std::string> expected = field_keys(to_toml(Config{}));
  const char* left_out = c.autoencoder.architecture == AutoencoderArchitecture::kImplicit
                             ? "conditional."
                             : "implicit.";
  for (auto it = expected.begin(); it != expected.end();)
    it = it->rfind(left_out, 0) == 0 ? expected.erase(it) : std::next(it);
  EXPECT_EQ(field_keys(text), expected) << path << " lacks or adds a field";
  EXPECT_EQ(text.rfind("# ", 0), 0u) << path << " starts without a header comment";
  std::istringstream lines(text);
  std::string line;
  while (std::getline(lines, line)) {
    if (!line.empty() && line[0] != '#' && line[0] != '[') {
      EXPECT_NE(line.find(" # "), std::string::npos) << path << ": no comment on: " << line;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Config, ShippedConfig,
                         ::testing::Values("tiny", "small", "demo", "quality", "paper",
                                           "implicit-tiny", "implicit-demo", "implicit-paper"));

// The values the configs are meant to have, field by field; paper's are the header defaults.
TEST(Config, ShippedValues) {
  const std::string dir = std::string(ARAPD_SOURCE_DIR) + "/configs/";

  Config tiny;
  tiny.run.checkpoint_every = 1;
  tiny.run.threads = 1;
  tiny.autoencoder.latent_dim = 8;
  tiny.autoencoder.channels = {8, 8};
  tiny.autoencoder.pooling = {4, 4};
  tiny.autoencoder.cheb_k = 3;
  tiny.autoencoder.mlp_hidden = 32;
  tiny.autoencoder.epochs = 3;
  tiny.autoencoder.batch_size = 4;
  tiny.diffusion.tokens = 2;
  tiny.diffusion.width = 16;
  tiny.diffusion.depth = 1;
  tiny.diffusion.heads = 2;
  tiny.diffusion.ff_width = 32;
  tiny.diffusion.mlp_hidden = 32;
  tiny.diffusion.mlp_layers = 2;
  tiny.diffusion.epochs = 3;
  tiny.diffusion.batch_size = 8;
  tiny.diffusion.lr = 1e-3;
  tiny.diffusion.ema_decay = 0.9;
  tiny.diffusion.steps = 6;
  tiny.regularizer.weight = 1.0;
  tiny.stages.rounds = 2;
  tiny.stages.autoencoder_epochs = 1;
  tiny.stages.diffusion_epochs = 1;
  tiny.stages.eval_samples = 6;
  tiny.stages.eval_fits = 2;
  tiny.regularizer.samples_per_step = 2;
  tiny.regularizer.samples_per_epoch = 8;
  tiny.regularizer.directions = 3;
  tiny.regularizer.sampler_steps = 4;
  tiny.scoring.synthetic_factor = 1;
  tiny.scoring.sampler_steps = 4;
  tiny.conditional.views = 2;
  tiny.conditional.view_points = 64;
  tiny.conditional.tokens = 4;
  tiny.conditional.radius = 0.3;
  tiny.conditional.neighbours = 8;
  tiny.conditional.width = 16;
  tiny.conditional.epochs = 3;
  tiny.conditional.rounds = 1;
  tiny.conditional.round_epochs = 1;
  EXPECT_EQ(read_config(dir + "tiny.toml"), tiny);

  // The recipe for ~200 shapes (the demo config until issue 15; docs/results.md's Table 1).
  Config small;
  small.run.checkpoint_every = 20;
  small.run.threads = 1;
  small.autoencoder.latent_dim = 32;
  small.autoencoder.channels = {16, 16, 16, 32};
  small.autoencoder.epochs = 100;
  small.diffusion.width = 64;
  small.diffusion.depth = 3;
  small.diffusion.ff_width = 128;
  small.diffusion.epochs = 400;
  small.diffusion.repeats = 4;
  small.diffusion.lr = 5e-4;
  // 4 rounds of 6 + 20 epochs: --stage all in about 5 minutes here.
  small.stages.rounds = 4;
  small.stages.autoencoder_epochs = 6;
  small.stages.diffusion_epochs = 20;
  small.stages.eval_samples = 64;
  small.stages.eval_fits = 16;
  small.regularizer.samples_per_step = 4;
  small.regularizer.samples_per_epoch = 256;
  small.regularizer.directions = 6;
  small.conditional.tokens = 8;
  small.conditional.width = 64;
  small.conditional.epochs = 200;
  EXPECT_EQ(read_config(dir + "small.toml"), small);

  // The small config's network, twice as wide, on ~10x the shapes: demo trains it for 150
  // epochs with rounds of 1 + 2 epochs (--stage all in ~13 minutes, e_r 9.6 mm; issue 15),
  // quality for 500 epochs of Stage I (e_r 4.8 mm; docs/results.md).
  Config demo = small;
  demo.run.checkpoint_every = 10;
  demo.autoencoder.latent_dim = 64;
  demo.autoencoder.channels = {32, 32, 32, 64};
  demo.autoencoder.epochs = 150;
  demo.autoencoder.lr_decay = 0.97;
  demo.diffusion.epochs = 40;
  demo.stages.autoencoder_epochs = 1;
  demo.stages.diffusion_epochs = 2;
  // 10x the codes per epoch: fewer views of fewer points, fewer epochs.
  demo.conditional.views = 4;
  demo.conditional.view_points = 384;
  demo.conditional.epochs = 30;
  demo.conditional.round_epochs = 5;
  EXPECT_EQ(read_config(dir + "demo.toml"), demo);

  Config quality = small;
  quality.run.checkpoint_every = 10;
  quality.autoencoder.latent_dim = 64;
  quality.autoencoder.channels = {32, 32, 32, 64};
  quality.autoencoder.epochs = 500;
  quality.autoencoder.lr_decay = 0.991;
  quality.diffusion.epochs = 60;
  quality.conditional = demo.conditional;
  EXPECT_EQ(read_config(dir + "quality.toml"), quality);

  // Paper appendix "Hyper Parameters": 200 + 200 epochs, the header's defaults.
  Config paper;
  paper.run.checkpoint_every = 10;
  paper.stages.eval_samples = 500;
  paper.stages.eval_fits = 100;
  EXPECT_EQ(read_config(dir + "paper.toml"), paper);

  // The implicit paper config: paper.toml's with the implicit architecture and the header's
  // [implicit] (PointNet++ SSG, GenCorres' decoder) but for two fields.
  Config implicit_paper = paper;
  implicit_paper.autoencoder.architecture = AutoencoderArchitecture::kImplicit;
  // The loss and meshing choices measured on the demo config (docs/training.md "Implicit loss
  // weights"); the header keeps the plain sum and no removal, as runs written before them had.
  implicit_paper.implicit.surface_weight = 10.0;
  implicit_paper.implicit.min_component_fraction = 0.01;
  EXPECT_EQ(read_config(dir + "implicit-paper.toml"), implicit_paper);
  const Config implicit_tiny = read_config(dir + "implicit-tiny.toml");
  EXPECT_EQ(implicit_tiny.autoencoder.architecture, AutoencoderArchitecture::kImplicit);
  EXPECT_EQ(implicit_tiny.implicit.centroids, (std::vector<int>{32, 8}));
  EXPECT_EQ(implicit_tiny.implicit.radii, (std::vector<double>{0.3, 0.6}));
  EXPECT_EQ(implicit_tiny.implicit.decoder_layers, 3);
}

TEST(Config, ImplicitSectionIsChecked) {
  const Config c = parse_config(
      "[autoencoder]\narchitecture = \"implicit\"\n[implicit]\nradii = [0.1, 1]\n", "t.toml");
  EXPECT_EQ(c.autoencoder.architecture, AutoencoderArchitecture::kImplicit);
  EXPECT_EQ(c.implicit.radii, (std::vector<double>{0.1, 1.0}));
  // Each message names the field and what was expected.
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"[implicit]\nradii = [0.1, -1.0]\n", "implicit.radii[1]"},
      {"[implicit]\nradii = [0.1, \"a\"]\n", "implicit.radii[1]"},
      {"[implicit]\ncentroids = [128]\n", "one entry per set-abstraction level"},
      {"[implicit]\ncentroids = [128, 256]\n", "implicit.centroids[1]"},
      {"[implicit]\nencoder_points = 100\n", "implicit.encoder_points"},
      {"[implicit]\ndecoder_skip = 8\n", "implicit.decoder_skip"},
      {"[implicit]\ngrid_coarse = 1\n", "implicit.grid_coarse"},
      {"[implicit]\nnosuch = 1\n", "unknown field implicit.nosuch"},
      {"[implicit]\nloss = \"sal\"\n", "implicit.loss"},
      {"[implicit]\nsald_gradient_weight = -1\n", "implicit.sald_gradient_weight"},
      {"[implicit]\nsurface_weight = -1\n", "implicit.surface_weight"},
      {"[implicit]\ndistance_weight = -1\n", "implicit.distance_weight"},
      {"[implicit]\nmin_component_fraction = 1\n", "implicit.min_component_fraction"},
  };
  for (const auto& [text, needle] : bad) {
    try {
      parse_config(text, "t.toml");
      ADD_FAILURE() << "accepted: " << text;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  }
}

TEST(Config, OverridesApplyOverTheText) {
  const Config c = parse_config("[stages]\nrounds = 4\n", "t.toml",
                                {"stages.rounds=0", "diffusion.generator=rectified_flow",
                                 "stages.latent_weighting=false", "regularizer.weight=0.25"});
  EXPECT_EQ(c.stages.rounds, 0);
  EXPECT_EQ(c.diffusion.generator, Generator::kRectifiedFlow);
  EXPECT_FALSE(c.stages.latent_weighting);
  EXPECT_EQ(c.regularizer.weight, 0.25);
  // The ARAPReg baseline in overrides; a prior without a variational encoder is refused.
  const Config arapreg =
      parse_config("", "t.toml", {"autoencoder.variational=true", "diffusion.generator=prior"});
  EXPECT_TRUE(arapreg.autoencoder.variational);
  try {
    parse_config("", "t.toml", {"diffusion.generator=prior"});
    ADD_FAILURE() << "prior without variational accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("autoencoder.variational"), std::string::npos) << e.what();
  }
  for (const std::string bad : {"stages.rounds", "rounds=1", "stages.rounds=-1", "stages.nosuch=1",
                                "nosuch.x=1", "stages.rounds=1.5"}) {
    try {
      parse_config("", "t.toml", {bad});
      ADD_FAILURE() << "override accepted: " << bad;
    } catch (const InputError& e) {
      EXPECT_FALSE(std::string(e.what()).empty());
    }
  }
}

TEST(Config, MissingFieldsKeepDefaults) {
  const Config c = parse_config("[autoencoder]\nlatent_dim = 16\n");
  Config expected;
  expected.autoencoder.latent_dim = 16;
  EXPECT_EQ(c, expected);
}

TEST(Config, IntegerIsAcceptedForDouble) {
  EXPECT_EQ(parse_config("[autoencoder]\nlr = 1\n").autoencoder.lr, 1.0);
  EXPECT_EQ(parse_config("[diffusion]\nsigma_max = 100\n").diffusion.sigma_max, 100.0);
}

TEST(Config, UnknownFieldNamesSectionFieldAndKnownFields) {
  const std::string e = error_of("[autoencoder]\nlatent_dimm = 8\n");
  EXPECT_NE(e.find("test.toml:2:1: unknown field"), std::string::npos) << e;
  EXPECT_NE(e.find("autoencoder.latent_dimm"), std::string::npos) << e;
  EXPECT_NE(e.find("latent_dim, channels"), std::string::npos) << e;
  EXPECT_NE(e.find("weight_decay"), std::string::npos) << e;

  const std::string nested = error_of("[diffusion.extra]\nx = 1\n");
  EXPECT_NE(nested.find("diffusion.extra"), std::string::npos) << nested;
}

TEST(Config, UnknownSectionNamesKnownSections) {
  const std::string e = error_of("[optimizer]\nlr = 1e-3\n");
  EXPECT_NE(e.find("test.toml"), std::string::npos) << e;
  EXPECT_NE(e.find("[optimizer]"), std::string::npos) << e;
  EXPECT_NE(e.find("[run], [autoencoder], [diffusion]"), std::string::npos) << e;

  const std::string top = error_of("seed = 1\n");
  EXPECT_NE(top.find("top-level field seed"), std::string::npos) << top;
  const std::string not_table = error_of("run = 1\n");
  EXPECT_NE(not_table.find("expected a section [run]"), std::string::npos) << not_table;
}

TEST(Config, WrongTypeNamesFieldAndExpectation) {
  struct Case {
    const char* text;
    const char* field;
    const char* expected;
  };
  const Case cases[] = {
      {"[autoencoder]\nlatent_dim = \"8\"\n", "autoencoder.latent_dim", "got a string (\"8\")"},
      {"[autoencoder]\nlatent_dim = 8.0\n", "autoencoder.latent_dim", "got a floating-point"},
      {"[run]\nthreads = true\n", "run.threads", "got a boolean"},
      {"[autoencoder]\nlr = \"fast\"\n", "autoencoder.lr", "expected a number > 0"},
      {"[autoencoder]\nchannels = 8\n", "autoencoder.channels", "expected an array of integers"},
      {"[autoencoder]\nchannels = [8, \"a\"]\n", "autoencoder.channels[1]", "got a string"},
      {"[autoencoder]\npooling = [4, 2.5]\n", "autoencoder.pooling[1]", "got a floating-point"},
      {"[autoencoder]\narchitecture = 3\n", "autoencoder.architecture",
       "expected one of \"chebyshev\", \"mlp\""},
      {"[autoencoder]\nloss = \"l3\"\n", "autoencoder.loss", "is not one of \"l1\", \"l2\""},
      {"[diffusion]\narchitecture = \"unet\"\n", "diffusion.architecture",
       "is not one of \"transformer\", \"mlp\""},
      {"[run]\nseed = 1.5\n", "run.seed", "expected an integer"},
  };
  for (const Case& c : cases) {
    const std::string e = error_of(c.text);
    EXPECT_NE(e.find(c.field), std::string::npos) << c.text << " -> " << e;
    EXPECT_NE(e.find(c.expected), std::string::npos) << c.text << " -> " << e;
    EXPECT_NE(e.find("test.toml:2:"), std::string::npos) << c.text << " -> " << e;
  }
}

TEST(Config, OutOfRangeNamesFieldValueAndRange) {
  struct Case {
    const char* text;
    const char* message;  // field, value and range
  };
  const Case cases[] = {
      {"[run]\nseed = -1\n", "run.seed = -1 is out of range: expected an integer in [0, "},
      {"[run]\ncheckpoint_every = -2\n", "run.checkpoint_every = -2 is out of range"},
      {"[autoencoder]\nlatent_dim = 0\n",
       "autoencoder.latent_dim = 0 is out of range: expected an integer in [1, 2147483647]"},
      {"[autoencoder]\nlatent_dim = 3000000000\n", "autoencoder.latent_dim = 3000000000"},
      {"[autoencoder]\nchannels = [8, 0]\npooling = [4, 4]\n", "autoencoder.channels[1] = 0"},
      {"[autoencoder]\ncheb_k = 0\n", "autoencoder.cheb_k = 0"},
      {"[autoencoder]\nepochs = -1\n", "autoencoder.epochs = -1"},
      {"[autoencoder]\nlr = 0\n", "autoencoder.lr = 0.0 is out of range: expected a number > 0"},
      {"[autoencoder]\nlr_decay = 0.0\n",
       "autoencoder.lr_decay = 0.0 is out of range: "
       "expected a number in (0.0, 1.0]"},
      {"[autoencoder]\nlr_decay = 1.5\n", "autoencoder.lr_decay = 1.5"},
      {"[autoencoder]\nweight_decay = -1e-4\n",
       "autoencoder.weight_decay = -1e-04 is out of range: expected a number >= 0.0"},
      {"[diffusion]\nema_decay = 1.0\n",
       "diffusion.ema_decay = 1.0 is out of range: expected "
       "a number in [0.0, 1.0)"},
      {"[diffusion]\nsigma_min = 0.0\n", "diffusion.sigma_min = 0.0"},
      {"[diffusion]\np_std = -1.2\n", "diffusion.p_std = -1.2"},
      {"[diffusion]\np_mean = nan\n",
       "diffusion.p_mean = nan is out of range: expected a "
       "finite number"},
      {"[diffusion]\nsigma_max = inf\n", "diffusion.sigma_max = inf"},
      {"[diffusion]\nsteps = 0\n", "diffusion.steps = 0"},
      {"[diffusion]\nrepeats = 0\n", "diffusion.repeats = 0"},
      {"[diffusion]\ns_noise = 0\n", "diffusion.s_noise = 0.0"},
      {"[diffusion]\ns_churn = -1\n", "diffusion.s_churn = -1.0"},
  };
  for (const Case& c : cases) {
    const std::string e = error_of(c.text);
    EXPECT_NE(e.find(c.message), std::string::npos) << c.text << " -> " << e;
    EXPECT_NE(e.find("test.toml:"), std::string::npos) << c.text << " -> " << e;
  }
}

TEST(Config, BoundsThemselvesAreAccepted) {
  const Config c = parse_config(
      "[run]\nseed = 9223372036854775807\ncheckpoint_every = 0\n[autoencoder]\nepochs = 0\n"
      "lr_decay = 1.0\nweight_decay = 0.0\n[diffusion]\nema_decay = 0.0\nepochs = 0\n"
      "s_tmin = 0.0\ns_tmax = 0.0\np_mean = -10\n");
  EXPECT_EQ(c.run.seed, 9223372036854775807ull);
  EXPECT_EQ(c.autoencoder.lr_decay, 1.0);
  EXPECT_EQ(c.diffusion.ema_decay, 0.0);
  EXPECT_EQ(c.diffusion.s_tmax, 0.0);  // s_tmax == s_tmin is allowed
  EXPECT_EQ(c.diffusion.p_mean, -10.0);
}

TEST(Config, CrossFieldChecks) {
  struct Case {
    const char* text;
    const char* message;
  };
  const Case cases[] = {
      {"[autoencoder]\nchannels = [8, 8, 8]\npooling = [4, 4]\n",
       "autoencoder.channels has 3 levels but autoencoder.pooling has 2"},
      {"[autoencoder]\nchannels = []\npooling = []\n", "must not be empty"},
      {"[autoencoder]\nlatent_dim = 30\n[diffusion]\ntokens = 8\n",
       "autoencoder.latent_dim = 30 is not divisible by diffusion.tokens = 8"},
      {"[diffusion]\nwidth = 30\nheads = 4\n",
       "diffusion.width = 30 is not divisible by diffusion.heads = 4"},
      {"[diffusion]\nsigma_min = 2.0\nsigma_max = 2.0\n",
       "diffusion.sigma_max = 2.0 must be greater than diffusion.sigma_min = 2.0"},
      {"[diffusion]\ns_tmin = 3.0\ns_tmax = 1.0\n",
       "diffusion.s_tmax = 1.0 must be at least diffusion.s_tmin = 3.0"},
      {"[autoencoder]\narap_weight = 0.1\n",
       "autoencoder.arap_weight > 0 regularizes codes z ~ N(0, I) (ARAPReg)"},
  };
  for (const Case& c : cases) {
    const std::string e = error_of(c.text);
    EXPECT_EQ(e.rfind("test.toml: ", 0), 0u) << e;
    EXPECT_NE(e.find(c.message), std::string::npos) << c.text << " -> " << e;
  }
  // The check sees the merged config: a default may be what conflicts.
  const std::string e = error_of("[autoencoder]\nlatent_dim = 12\n");  // default tokens = 8
  EXPECT_NE(e.find("diffusion.tokens = 8"), std::string::npos) << e;
}

TEST(Config, SyntaxErrorHasLineAndColumn) {
  const std::string e = error_of("[run]\nseed = 1\nthreads = = 2\n", "broken.toml");
  EXPECT_EQ(e.rfind("broken.toml:3:", 0), 0u) << e;
  EXPECT_NE(e.find("TOML syntax error at line 3, column"), std::string::npos) << e;

  const std::string duplicate = error_of("[run]\nseed = 1\nseed = 2\n");
  EXPECT_NE(duplicate.find("test.toml:3:"), std::string::npos) << duplicate;
}

TEST(Config, ReadConfigNamesThePath) {
  const std::string missing = "/nonexistent-arapd-dir/missing.toml";
  try {
    read_config(missing);
    FAIL() << "no error for a missing file";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(missing), std::string::npos) << e.what();
  }
  const std::string dir = std::filesystem::temp_directory_path().string();
  EXPECT_THROW(read_config(dir), InputError);

  // A file's errors are reported against its path.
  const std::string path = dir + "/arapd_config_test_" + std::to_string(::getpid()) + ".toml";
  {
    std::ofstream out(path);
    out << "[diffusion]\nheads = 0\n";
  }
  try {
    read_config(path);
    ADD_FAILURE() << "no error for heads = 0";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()).rfind(path + ":2:", 0), 0u) << e.what();
  }
  std::remove(path.c_str());
}

}  // namespace
}  // namespace arapd::learn
