#include "learn/common/config.h"

#include <toml++/toml.h>

#include <charconv>
#include <climits>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <limits>
#include <sstream>
#include <tuple>
#include <utility>

#include "geometry/core/error.h"

// DESIGN.md section 7: a config with an unknown or out-of-range field is bad input that gets a
// clear error naming the file, the field and what was expected, before any training starts.

namespace arapd::learn {
namespace {

using geometry::InputError;

constexpr double kInf = std::numeric_limits<double>::infinity();

// The shortest text that reads back to exactly `x` (std::to_chars is locale-independent and
// round-trips), made a TOML float: an integral value gets ".0" so that it does not read back as
// an integer, and 1e30 comes out as "1e+30", which TOML accepts.
std::string format_double(double x) {
  if (std::isnan(x)) return "nan";
  if (std::isinf(x)) return x > 0 ? "inf" : "-inf";
  char buffer[64];
  const std::to_chars_result r = std::to_chars(buffer, buffer + sizeof buffer, x);
  std::string s(buffer, r.ptr);
  if (s.find_first_of(".e") == std::string::npos) s += ".0";
  return s;
}

std::string in_quotes(std::string_view s) {
  return "\"" + std::string(s) + "\"";
}

// "source:line:column", the position editors jump to, of a node or a key (an unknown field is
// reported at its name, not its value); just the source where toml++ has no position.
template <class Located>
std::string where(const std::string& source, const Located& located) {
  // A value given by --set carries the override as its source ("override 'a.b=c'"): blame that,
  // not the config file.
  const auto& origin = located.source().path;
  if (origin && origin->rfind("override '", 0) == 0) return *origin;
  const toml::source_position& p = located.source().begin;
  if (!p) return source;
  return source + ":" + std::to_string(p.line) + ":" + std::to_string(p.column);
}

// What was found instead, for wrong-type messages: the type and, for a scalar, its value.
std::string describe(const toml::node& node) {
  if (const auto* v = node.as_integer()) return "an integer (" + std::to_string(v->get()) + ")";
  if (const auto* v = node.as_floating_point()) {
    return "a floating-point number (" + format_double(v->get()) + ")";
  }
  if (const auto* v = node.as_string()) return "a string (" + in_quotes(v->get()) + ")";
  if (const auto* v = node.as_boolean()) return v->get() ? "a boolean (true)" : "a boolean (false)";
  switch (node.type()) {
    case toml::node_type::table:
      return "a table";
    case toml::node_type::array:
      return "an array";
    case toml::node_type::date:
      return "a date";
    case toml::node_type::time:
      return "a time";
    case toml::node_type::date_time:
      return "a date-time";
    default:
      return "a value of unknown type";
  }
}

std::string join(const std::vector<std::string>& items, const std::string& before = "",
                 const std::string& after = "") {
  std::string s;
  for (const std::string& item : items) s += (s.empty() ? "" : ", ") + before + item + after;
  return s;
}

// An allowed interval of a floating-point field; the bounds are open or closed as in the header
// comments. Non-finite values are never allowed: no field has a meaning for them.
struct DoubleRange {
  double lo = -kInf;
  bool lo_open = false;
  double hi = kInf;
  bool hi_open = false;

  bool contains(double x) const {
    if (!std::isfinite(x)) return false;
    if (lo_open ? !(x > lo) : !(x >= lo)) return false;
    return hi_open ? x < hi : x <= hi;
  }
  std::string text() const {
    const bool has_lo = std::isfinite(lo), has_hi = std::isfinite(hi);
    if (has_lo && has_hi) {
      return std::string("a number in ") + (lo_open ? "(" : "[") + format_double(lo) + ", " +
             format_double(hi) + (hi_open ? ")" : "]");
    }
    if (has_lo) return std::string("a number ") + (lo_open ? "> " : ">= ") + format_double(lo);
    return "a finite number";
  }
};

DoubleRange positive() {
  return {0.0, true};
}
DoubleRange non_negative() {
  return {0.0, false};
}
DoubleRange any_finite() {
  return {};
}

std::string int_range_text(std::int64_t lo, std::int64_t hi) {
  return "an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
}

// Reads the fields of one section. Each read remembers its field name, so that reject_unknown()
// can name what is left over together with the list of known fields (a typo then names both).
class SectionReader {
 public:
  SectionReader(const toml::table* table, std::string section, const std::string& source)
      : table_(table), section_(std::move(section)), source_(source) {}

  void integer(const char* name, int& out, std::int64_t lo, std::int64_t hi = INT_MAX) {
    if (const toml::node* node = find(name)) {
      out = static_cast<int>(read_integer(*node, qualified(name), lo, hi));
    }
  }

  // TOML integers are signed 64-bit, so a seed is one in [0, 2^63 - 1].
  void seed(const char* name, std::uint64_t& out) {
    if (const toml::node* node = find(name)) {
      const std::int64_t max = std::numeric_limits<std::int64_t>::max();
      out = static_cast<std::uint64_t>(read_integer(*node, qualified(name), 0, max));
    }
  }

  void boolean(const char* name, bool& out) {
    const toml::node* node = find(name);
    if (!node) return;
    const auto* v = node->as_boolean();
    if (!v) {
      throw InputError(where(source_, *node) + ": " + qualified(name) +
                       ": expected a boolean (true or false), got " + describe(*node));
    }
    out = v->get();
  }

  // An integer is accepted for a double ("lr = 1"); a double is never accepted for an integer.
  void real(const char* name, double& out, const DoubleRange& range) {
    const toml::node* node = find(name);
    if (!node) return;
    double x = 0.0;
    if (const auto* v = node->as_floating_point()) {
      x = v->get();
    } else if (const auto* i = node->as_integer()) {
      x = static_cast<double>(i->get());
    } else {
      throw InputError(where(source_, *node) + ": " + qualified(name) + ": expected " +
                       range.text() + ", got " + describe(*node));
    }
    if (!range.contains(x)) {
      throw InputError(where(source_, *node) + ": " + qualified(name) + " = " + format_double(x) +
                       " is out of range: expected " + range.text());
    }
    out = x;
  }

  void int_list(const char* name, std::vector<int>& out, std::int64_t lo) {
    const toml::node* node = find(name);
    if (!node) return;
    const toml::array* array = node->as_array();
    if (!array) {
      throw InputError(where(source_, *node) + ": " + qualified(name) +
                       ": expected an array of integers >= " + std::to_string(lo) + ", got " +
                       describe(*node));
    }
    std::vector<int> values;
    for (std::size_t i = 0; i < array->size(); ++i) {
      const std::string element = qualified(name) + "[" + std::to_string(i) + "]";
      values.push_back(static_cast<int>(read_integer(*array->get(i), element, lo, INT_MAX)));
    }
    out = std::move(values);
  }

  void real_list(const char* name, std::vector<double>& out, const DoubleRange& range) {
    const toml::node* node = find(name);
    if (!node) return;
    const toml::array* array = node->as_array();
    if (!array) {
      throw InputError(where(source_, *node) + ": " + qualified(name) + ": expected an array of " +
                       range.text() + ", got " + describe(*node));
    }
    std::vector<double> values;
    for (std::size_t i = 0; i < array->size(); ++i) {
      const toml::node& element = *array->get(i);
      const std::string label = qualified(name) + "[" + std::to_string(i) + "]";
      double x = 0.0;
      if (const auto* v = element.as_floating_point()) {
        x = v->get();
      } else if (const auto* v = element.as_integer()) {
        x = static_cast<double>(v->get());
      } else {
        throw InputError(where(source_, element) + ": " + label + ": expected " + range.text() +
                         ", got " + describe(element));
      }
      if (!range.contains(x)) {
        throw InputError(where(source_, element) + ": " + label + " = " + format_double(x) +
                         " is out of range: expected " + range.text());
      }
      values.push_back(x);
    }
    out = std::move(values);
  }

  // A closed enum selected by its name (STYLE.md: a config field selects from a closed enum).
  template <class Enum>
  void choice(const char* name, Enum& out,
              std::initializer_list<std::pair<const char*, Enum>> choices) {
    choice_in(name, out, choices);
  }
  template <class Enum, std::size_t N>
  void choice(const char* name, Enum& out, const std::pair<const char*, Enum> (&choices)[N]) {
    choice_in(name, out, choices);
  }

  void reject_unknown() const {
    if (!table_) return;
    for (const auto& [key, node] : *table_) {
      bool known = false;
      for (const std::string& k : known_) known = known || key.str() == k;
      if (!known) {
        throw InputError(where(source_, key) + ": unknown field " + qualified(key.str()) +
                         "; the fields of [" + section_ + "] are: " + join(known_));
      }
    }
  }

 private:
  const toml::node* find(const char* name) {
    known_.emplace_back(name);
    return table_ ? table_->get(name) : nullptr;
  }

  template <class Enum, class Choices>
  void choice_in(const char* name, Enum& out, const Choices& choices) {
    const toml::node* node = find(name);
    if (!node) return;
    std::vector<std::string> names;
    for (const auto& c : choices) names.push_back(in_quotes(c.first));
    const auto* s = node->as_string();
    if (!s) {
      throw InputError(where(source_, *node) + ": " + qualified(name) + ": expected one of " +
                       join(names) + ", got " + describe(*node));
    }
    for (const auto& c : choices) {
      if (s->get() == c.first) {
        out = c.second;
        return;
      }
    }
    throw InputError(where(source_, *node) + ": " + qualified(name) + " = " + in_quotes(s->get()) +
                     " is not one of " + join(names));
  }

  std::string qualified(std::string_view name) const { return section_ + "." + std::string(name); }

  std::int64_t read_integer(const toml::node& node, const std::string& field, std::int64_t lo,
                            std::int64_t hi) const {
    const auto* v = node.as_integer();
    if (!v) {
      throw InputError(where(source_, node) + ": " + field + ": expected " +
                       int_range_text(lo, hi) + ", got " + describe(node));
    }
    const std::int64_t x = v->get();
    if (x < lo || x > hi) {
      throw InputError(where(source_, node) + ": " + field + " = " + std::to_string(x) +
                       " is out of range: expected " + int_range_text(lo, hi));
    }
    return x;
  }

  const toml::table* table_;  // null where the section is absent: every field keeps its default
  std::string section_;
  const std::string& source_;
  std::vector<std::string> known_;
};

// The choices of the enum fields read by name, shared by the reader and to_toml.
constexpr std::pair<const char*, Generator> kGenerators[] = {
    {"edm", Generator::kEdm},
    {"rectified_flow", Generator::kRectifiedFlow},
    {"prior", Generator::kPrior}};
constexpr std::pair<const char*, AutoencoderArchitecture> kArchitectures[] = {
    {"chebyshev", AutoencoderArchitecture::kChebyshev},
    {"mlp", AutoencoderArchitecture::kMlp},
    {"implicit", AutoencoderArchitecture::kImplicit}};
constexpr std::pair<const char*, EmaPolicy> kEmaPolicies[] = {{"carry", EmaPolicy::kCarry},
                                                              {"restart", EmaPolicy::kRestart}};
constexpr std::pair<const char*, geometry::FitMode> kScoreFits[] = {
    {"rigid", geometry::FitMode::kRigid},
    {"similarity", geometry::FitMode::kSimilarity},
    {"affine", geometry::FitMode::kAffine}};

template <class Enum, std::size_t N>
const char* choice_name(const std::pair<const char*, Enum> (&choices)[N], Enum value) {
  for (const auto& c : choices)
    if (c.second == value) return c.first;
  return "?";
}
void read_run(SectionReader& r, RunConfig& c) {
  r.seed("seed", c.seed);
  r.integer("checkpoint_every", c.checkpoint_every, 0);
  r.integer("threads", c.threads, 0);
}

void read_autoencoder(SectionReader& r, AutoencoderConfig& c) {
  r.choice("architecture", c.architecture, kArchitectures);
  r.integer("latent_dim", c.latent_dim, 1);
  r.int_list("channels", c.channels, 1);
  r.int_list("pooling", c.pooling, 1);
  r.integer("cheb_k", c.cheb_k, 1);
  r.integer("mlp_hidden", c.mlp_hidden, 1);
  r.choice("loss", c.loss, {{"l1", ReconstructionLoss::kL1}, {"l2", ReconstructionLoss::kL2}});
  r.integer("epochs", c.epochs, 0);
  r.integer("batch_size", c.batch_size, 1);
  r.real("lr", c.lr, positive());
  r.real("lr_decay", c.lr_decay, {0.0, true, 1.0, false});
  r.integer("lr_decay_every", c.lr_decay_every, 1);
  r.real("weight_decay", c.weight_decay, non_negative());
  r.boolean("variational", c.variational);
  r.real("kl_weight", c.kl_weight, non_negative());
  r.choice("kernel", c.kernel,
           {{"fused", AutoencoderKernel::kFused}, {"reference", AutoencoderKernel::kReference}});
  r.real("arap_weight", c.arap_weight, non_negative());
  r.integer("arap_samples", c.arap_samples, 1);
  r.integer("arap_epochs", c.arap_epochs, 0);
}

void read_diffusion(SectionReader& r, DiffusionConfig& c) {
  r.choice("generator", c.generator, kGenerators);
  r.choice(
      "architecture", c.architecture,
      {{"transformer", DenoiserArchitecture::kTransformer}, {"mlp", DenoiserArchitecture::kMlp}});
  r.integer("tokens", c.tokens, 1);
  r.integer("width", c.width, 1);
  r.integer("depth", c.depth, 1);
  r.integer("heads", c.heads, 1);
  r.integer("ff_width", c.ff_width, 1);
  r.integer("mlp_hidden", c.mlp_hidden, 1);
  r.integer("mlp_layers", c.mlp_layers, 1);
  r.integer("epochs", c.epochs, 0);
  r.integer("repeats", c.repeats, 1);
  r.integer("batch_size", c.batch_size, 1);
  r.real("lr", c.lr, positive());
  r.real("ema_decay", c.ema_decay, {0.0, false, 1.0, true});
  r.real("p_mean", c.p_mean, any_finite());
  r.real("p_std", c.p_std, positive());
  r.real("sigma_min", c.sigma_min, positive());
  r.real("sigma_max", c.sigma_max, positive());
  r.real("rho", c.rho, positive());
  r.integer("steps", c.steps, 1);
  r.real("s_churn", c.s_churn, non_negative());
  r.real("s_tmin", c.s_tmin, non_negative());
  r.real("s_tmax", c.s_tmax, non_negative());
  r.real("s_noise", c.s_noise, positive());
}

void read_stages(SectionReader& r, StagesConfig& c) {
  r.integer("rounds", c.rounds, 0);
  r.integer("autoencoder_epochs", c.autoencoder_epochs, 0);
  r.integer("diffusion_epochs", c.diffusion_epochs, 0);
  r.boolean("decoder_regularizer", c.decoder_regularizer);
  r.boolean("latent_weighting", c.latent_weighting);
  r.choice("ema", c.ema, kEmaPolicies);
  r.integer("eval_samples", c.eval_samples, 0);
  r.integer("eval_fits", c.eval_fits, 0);
}

void read_regularizer(SectionReader& r, RegularizerConfig& c) {
  r.real("weight", c.weight, non_negative());
  r.integer("samples_per_step", c.samples_per_step, 1);
  r.integer("samples_per_epoch", c.samples_per_epoch, 1);
  r.integer("directions", c.directions, 0);
  r.real("fd_step", c.fd_step, positive());
  r.real("delta", c.delta, positive());
  r.real("lr", c.lr, positive());
  r.integer("sampler_steps", c.sampler_steps, 1);
}

void read_scoring(SectionReader& r, ScoringConfig& c) {
  r.real("p_c", c.r_deform.p_c, {0.0, false, 100.0, false});
  r.choice("fit", c.r_deform.mode, kScoreFits);
  r.integer("top_k", c.r_deform.top_k, 1);
  r.integer("synthetic_factor", c.synthetic_factor, 0);
  r.real("sigma0_factor", c.sigma0_factor, positive());
  r.real("synthetic_weight", c.synthetic_weight, non_negative());
  r.real("eta_factor", c.eta_factor, positive());
  r.integer("sampler_steps", c.sampler_steps, 1);
}

void read_implicit(SectionReader& r, ImplicitConfig& c) {
  r.int_list("centroids", c.centroids, 1);
  r.real_list("radii", c.radii, positive());
  r.int_list("neighbours", c.neighbours, 1);
  r.int_list("level_widths", c.level_widths, 2);
  r.integer("global_width", c.global_width, 4);
  r.integer("encoder_points", c.encoder_points, 0);
  r.integer("decoder_width", c.decoder_width, 1);
  r.integer("decoder_layers", c.decoder_layers, 1);
  r.integer("decoder_skip", c.decoder_skip, 0);
  r.integer("surface_points", c.surface_points, 1);
  r.integer("far_samples", c.far_samples, 0);
  r.real("near_sigma", c.near_sigma, positive());
  r.real("surface_weight", c.surface_weight, non_negative());
  r.real("eikonal_weight", c.eikonal_weight, non_negative());
  r.real("normal_weight", c.normal_weight, non_negative());
  r.real("distance_weight", c.distance_weight, non_negative());
  r.choice("loss", c.loss, {{"igr", ImplicitLoss::kIgr}, {"sald", ImplicitLoss::kSald}});
  r.real("sald_gradient_weight", c.sald_gradient_weight, non_negative());
  r.real("box_padding", c.box_padding, non_negative());
  r.integer("grid_coarse", c.grid_coarse, 2);
  r.integer("grid_levels", c.grid_levels, 0, 8);
  r.real("min_component_fraction", c.min_component_fraction, DoubleRange{0.0, false, 1.0, true});
  r.integer("stage_grid_levels", c.stage_grid_levels, 0, 8);
  r.integer("deform_steps", c.deform_steps, 1);
}

// The implicit path's constraints (checked for every config: the defaults satisfy them).
void check_implicit(const Config& config, const std::string& source) {
  const ImplicitConfig& c = config.implicit;
  const std::size_t levels = c.centroids.size();
  if (levels == 0 || c.radii.size() != levels || c.neighbours.size() != levels ||
      c.level_widths.size() != levels) {
    throw InputError(source + ": implicit.centroids, radii, neighbours and level_widths must " +
                     "have one entry per set-abstraction level (>= 1 level); got " +
                     std::to_string(levels) + ", " + std::to_string(c.radii.size()) + ", " +
                     std::to_string(c.neighbours.size()) + " and " +
                     std::to_string(c.level_widths.size()));
  }
  for (std::size_t l = 1; l < levels; ++l) {
    if (c.centroids[l] > c.centroids[l - 1]) {
      throw InputError(source + ": implicit.centroids[" + std::to_string(l) +
                       "] = " + std::to_string(c.centroids[l]) + " exceeds the level before it (" +
                       std::to_string(c.centroids[l - 1]) +
                       "): each level samples its centroids from the previous level's");
    }
  }
  if (c.encoder_points > 0 && c.encoder_points < c.centroids[0]) {
    throw InputError(source + ": implicit.encoder_points = " + std::to_string(c.encoder_points) +
                     " is fewer than implicit.centroids[0] = " + std::to_string(c.centroids[0]));
  }
  if (c.decoder_skip >= c.decoder_layers) {
    throw InputError(source + ": implicit.decoder_skip = " + std::to_string(c.decoder_skip) +
                     " must be below implicit.decoder_layers = " +
                     std::to_string(c.decoder_layers) + " (0 = no skip connection)");
  }
}

// Constraints between fields, checked on the merged result (a field may keep its default).
void check_cross_fields(const Config& c, const std::string& source) {
  const AutoencoderConfig& ae = c.autoencoder;
  const DiffusionConfig& dm = c.diffusion;
  if (ae.channels.empty() || ae.pooling.empty()) {
    throw InputError(source +
                     ": autoencoder.channels and autoencoder.pooling must not be empty"
                     " (the encoder needs at least one level)");
  }
  if (ae.channels.size() != ae.pooling.size()) {
    throw InputError(source + ": autoencoder.channels has " + std::to_string(ae.channels.size()) +
                     " levels but autoencoder.pooling has " + std::to_string(ae.pooling.size()) +
                     "; every encoder level needs one pooling factor");
  }
  if (ae.latent_dim % dm.tokens != 0) {
    throw InputError(source + ": autoencoder.latent_dim = " + std::to_string(ae.latent_dim) +
                     " is not divisible by diffusion.tokens = " + std::to_string(dm.tokens) +
                     " (the latent code is split into tokens of equal size)");
  }
  if (dm.width % dm.heads != 0) {
    throw InputError(source + ": diffusion.width = " + std::to_string(dm.width) +
                     " is not divisible by diffusion.heads = " + std::to_string(dm.heads));
  }
  if (!(dm.sigma_max > dm.sigma_min)) {
    throw InputError(source + ": diffusion.sigma_max = " + format_double(dm.sigma_max) +
                     " must be greater than diffusion.sigma_min = " + format_double(dm.sigma_min));
  }
  if (dm.generator == Generator::kPrior && !ae.variational) {
    throw InputError(source +
                     ": diffusion.generator = \"prior\" samples z ~ N(0, I), which only a "
                     "variational autoencoder is trained for; set autoencoder.variational = true");
  }
  if (ae.arap_weight > 0 && !ae.variational) {
    throw InputError(source +
                     ": autoencoder.arap_weight > 0 regularizes codes z ~ N(0, I) (ARAPReg), "
                     "which only a variational autoencoder is trained for; set "
                     "autoencoder.variational = true");
  }
  if (c.stages.eval_fits > c.stages.eval_samples) {
    throw InputError(source + ": stages.eval_fits = " + std::to_string(c.stages.eval_fits) +
                     " exceeds stages.eval_samples = " + std::to_string(c.stages.eval_samples) +
                     " (e_t is measured on the first eval_fits of the sampled shapes)");
  }
  if (c.regularizer.directions > ae.latent_dim) {
    throw InputError(source +
                     ": regularizer.directions = " + std::to_string(c.regularizer.directions) +
                     " exceeds autoencoder.latent_dim = " + std::to_string(ae.latent_dim) +
                     " (0 means all d directions)");
  }
  if (!(dm.s_tmax >= dm.s_tmin)) {
    throw InputError(source + ": diffusion.s_tmax = " + format_double(dm.s_tmax) +
                     " must be at least diffusion.s_tmin = " + format_double(dm.s_tmin));
  }
  check_implicit(c, source);
  if (c.conditional.tokens > c.conditional.view_points) {
    throw InputError(
        source + ": conditional.tokens = " + std::to_string(c.conditional.tokens) +
        " exceeds conditional.view_points = " + std::to_string(c.conditional.view_points) +
        " (the tokens are centroids drawn from the view's points)");
  }
}

const char* name(AutoencoderArchitecture a) {
  return choice_name(kArchitectures, a);
}
const char* name(AutoencoderKernel k) {
  return k == AutoencoderKernel::kReference ? "reference" : "fused";
}
const char* name(ReconstructionLoss l) {
  return l == ReconstructionLoss::kL2 ? "l2" : "l1";
}
const char* name(DenoiserArchitecture a) {
  return a == DenoiserArchitecture::kMlp ? "mlp" : "transformer";
}
const char* name(Generator g) {
  return choice_name(kGenerators, g);
}
const char* name(EmaPolicy e) {
  return choice_name(kEmaPolicies, e);
}
const char* name(geometry::FitMode f) {
  return choice_name(kScoreFits, f);
}
const char* boolean_text(bool b) {
  return b ? "true" : "false";
}

std::string format_list(const std::vector<int>& values) {
  std::string s = "[";
  for (std::size_t i = 0; i < values.size(); ++i) s += (i ? ", " : "") + std::to_string(values[i]);
  return s + "]";
}
std::string format_list(const std::vector<double>& values) {
  std::string s = "[";
  for (std::size_t i = 0; i < values.size(); ++i) s += (i ? ", " : "") + format_double(values[i]);
  return s + "]";
}

// Every field, in declaration order, so that operator== cannot miss one that to_toml writes.
auto fields(const RunConfig& c) {
  return std::tie(c.seed, c.checkpoint_every, c.threads);
}
auto fields(const AutoencoderConfig& c) {
  return std::tie(c.architecture, c.latent_dim, c.channels, c.pooling, c.cheb_k, c.mlp_hidden,
                  c.loss, c.epochs, c.batch_size, c.lr, c.lr_decay, c.lr_decay_every,
                  c.weight_decay, c.variational, c.kl_weight, c.kernel, c.arap_weight,
                  c.arap_samples, c.arap_epochs);
}
auto fields(const DiffusionConfig& c) {
  return std::tie(c.generator, c.architecture, c.tokens, c.width, c.depth, c.heads, c.ff_width,
                  c.mlp_hidden, c.mlp_layers, c.epochs, c.repeats, c.batch_size, c.lr, c.ema_decay,
                  c.p_mean, c.p_std, c.sigma_min, c.sigma_max, c.rho, c.steps, c.s_churn, c.s_tmin,
                  c.s_tmax, c.s_noise);
}
auto fields(const StagesConfig& c) {
  return std::tie(c.rounds, c.autoencoder_epochs, c.diffusion_epochs, c.decoder_regularizer,
                  c.latent_weighting, c.ema, c.eval_samples, c.eval_fits);
}
auto fields(const RegularizerConfig& c) {
  return std::tie(c.weight, c.samples_per_step, c.samples_per_epoch, c.directions, c.fd_step,
                  c.delta, c.lr, c.sampler_steps);
}
auto fields(const ScoringConfig& c) {
  return std::tie(c.r_deform.p_c, c.r_deform.mode, c.r_deform.top_k, c.synthetic_factor,
                  c.sigma0_factor, c.synthetic_weight, c.eta_factor, c.sampler_steps);
}
auto fields(const ImplicitConfig& c) {
  return std::tie(c.centroids, c.radii, c.neighbours, c.level_widths, c.global_width,
                  c.encoder_points, c.decoder_width, c.decoder_layers, c.decoder_skip,
                  c.surface_points, c.far_samples, c.near_sigma, c.surface_weight, c.eikonal_weight,
                  c.normal_weight, c.distance_weight, c.loss, c.sald_gradient_weight, c.box_padding,
                  c.grid_coarse, c.grid_levels, c.min_component_fraction, c.stage_grid_levels,
                  c.deform_steps);
}

auto fields(const ConditionalConfig& c) {
  return std::tie(c.views, c.view_points, c.view_noise, c.tokens, c.radius, c.neighbours, c.width,
                  c.epochs, c.rounds, c.round_epochs, c.latent_weighting, c.synthetic_factor,
                  c.synthetic_weight);
}

// Applies one "section.field=value" override to the parsed tree. The value is read as TOML; a
// bare word that is not TOML ("prior") is taken as a string.
void apply_override(toml::table& root, const std::string& override_text) {
  const std::string label = "override '" + override_text + "'";
  const std::size_t eq = override_text.find('=');
  const std::size_t dot = override_text.find('.');
  if (eq == std::string::npos || dot == std::string::npos || dot > eq || dot == 0 ||
      dot + 1 == eq) {
    throw InputError(label + ": expected section.field=value (e.g. stages.rounds=0)");
  }
  const std::string section = override_text.substr(0, dot);
  const std::string field = override_text.substr(dot + 1, eq - dot - 1);
  const std::string value = override_text.substr(eq + 1);
  toml::table parsed;
  try {
    parsed = toml::parse("v = " + value, std::string_view(label));
  } catch (const toml::parse_error&) {
    try {
      parsed = toml::parse("v = \"" + value + "\"", std::string_view(label));
    } catch (const toml::parse_error& e) {
      throw InputError(label + ": the value is not TOML: " + std::string(e.description()));
    }
  }
  toml::node* existing = root.get(section);
  if (existing && !existing->is_table()) {
    throw InputError(label + ": " + section + " is not a section");
  }
  if (!existing) root.insert(section, toml::table{});
  // Moved, not copied: toml++ keeps a node's source (the override's label) only on a move.
  root[section].as_table()->insert_or_assign(field, std::move(*parsed.get("v")));
}

}  // namespace

void read_conditional(SectionReader& r, ConditionalConfig& c) {
  r.integer("views", c.views, 1);
  r.integer("view_points", c.view_points, 16);
  r.real("view_noise", c.view_noise, non_negative());
  r.integer("tokens", c.tokens, 1);
  r.real("radius", c.radius, positive());
  r.integer("neighbours", c.neighbours, 1);
  r.integer("width", c.width, 2);
  r.integer("epochs", c.epochs, 0);
  r.integer("rounds", c.rounds, 0);
  r.integer("round_epochs", c.round_epochs, 0);
  r.boolean("latent_weighting", c.latent_weighting);
  r.integer("synthetic_factor", c.synthetic_factor, 0);
  r.real("synthetic_weight", c.synthetic_weight, non_negative());
}

Config parse_config(std::string_view toml_text, const std::string& source,
                    const std::vector<std::string>& overrides) {
  toml::table root;
  try {
    root = toml::parse(toml_text, std::string_view(source));
  } catch (const toml::parse_error& e) {
    const toml::source_position& p = e.source().begin;
    throw InputError(source + ":" + std::to_string(p.line) + ":" + std::to_string(p.column) +
                     ": TOML syntax error at line " + std::to_string(p.line) + ", column " +
                     std::to_string(p.column) + ": " + std::string(e.description()));
  }

  for (const std::string& o : overrides) apply_override(root, o);

  const std::vector<std::string> sections = {"run",      "autoencoder", "diffusion",
                                             "stages",   "regularizer", "scoring",
                                             "implicit", "conditional"};
  for (const auto& [key, node] : root) {
    bool known = false;
    for (const std::string& s : sections) known = known || key.str() == s;
    if (!known) {
      throw InputError(where(source, key) + ": unknown " +
                       (node.is_table() ? "section [" + std::string(key.str()) + "]"
                                        : "top-level field " + std::string(key.str())) +
                       "; the sections are: " + join(sections, "[", "]"));
    }
    if (!node.is_table()) {
      throw InputError(where(source, node) + ": " + std::string(key.str()) +
                       ": expected a section [" + std::string(key.str()) + "], got " +
                       describe(node));
    }
  }

  Config config;
  auto read_section = [&](const char* name, auto&& read, auto& into) {
    SectionReader reader(root[name].as_table(), name, source);
    read(reader, into);
    reader.reject_unknown();
  };
  read_section("run", read_run, config.run);
  read_section("autoencoder", read_autoencoder, config.autoencoder);
  read_section("diffusion", read_diffusion, config.diffusion);
  read_section("stages", read_stages, config.stages);
  read_section("regularizer", read_regularizer, config.regularizer);
  read_section("scoring", read_scoring, config.scoring);
  read_section("implicit", read_implicit, config.implicit);
  read_section("conditional", read_conditional, config.conditional);

  check_cross_fields(config, source);
  return config;
}

Config read_config(const std::string& path, const std::vector<std::string>& overrides) {
  // A directory opens as a stream on Linux and reads as empty, which would silently give the
  // defaults; reject it by name like any other unreadable path.
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) {
    throw InputError(path + ": cannot read the config file: it is a directory");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open the config file for reading");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw InputError(path + ": error while reading the config file");
  return parse_config(text.str(), path, overrides);
}

std::string to_toml(const Config& config) {
  const RunConfig& run = config.run;
  const AutoencoderConfig& ae = config.autoencoder;
  const DiffusionConfig& dm = config.diffusion;
  std::ostringstream out;
  out << "# ARAPDiffusion training configuration; learn/common/config.h documents every field.\n"
      << "\n[run]\n"
      << "seed = " << run.seed << "\n"
      << "checkpoint_every = " << run.checkpoint_every << "\n"
      << "threads = " << run.threads << "\n"
      << "\n[autoencoder]\n"
      << "architecture = " << in_quotes(name(ae.architecture)) << "\n"
      << "latent_dim = " << ae.latent_dim << "\n"
      << "channels = " << format_list(ae.channels) << "\n"
      << "pooling = " << format_list(ae.pooling) << "\n"
      << "cheb_k = " << ae.cheb_k << "\n"
      << "mlp_hidden = " << ae.mlp_hidden << "\n"
      << "loss = " << in_quotes(name(ae.loss)) << "\n"
      << "epochs = " << ae.epochs << "\n"
      << "batch_size = " << ae.batch_size << "\n"
      << "lr = " << format_double(ae.lr) << "\n"
      << "lr_decay = " << format_double(ae.lr_decay) << "\n"
      << "lr_decay_every = " << ae.lr_decay_every << "\n"
      << "weight_decay = " << format_double(ae.weight_decay) << "\n"
      << "variational = " << boolean_text(ae.variational) << "\n"
      << "kl_weight = " << format_double(ae.kl_weight) << "\n"
      << "kernel = " << in_quotes(name(ae.kernel)) << "\n"
      << "arap_weight = " << format_double(ae.arap_weight) << "\n"
      << "arap_samples = " << ae.arap_samples << "\n"
      << "arap_epochs = " << ae.arap_epochs << "\n"
      << "\n[diffusion]\n"
      << "generator = " << in_quotes(name(dm.generator)) << "\n"
      << "architecture = " << in_quotes(name(dm.architecture)) << "\n"
      << "tokens = " << dm.tokens << "\n"
      << "width = " << dm.width << "\n"
      << "depth = " << dm.depth << "\n"
      << "heads = " << dm.heads << "\n"
      << "ff_width = " << dm.ff_width << "\n"
      << "mlp_hidden = " << dm.mlp_hidden << "\n"
      << "mlp_layers = " << dm.mlp_layers << "\n"
      << "epochs = " << dm.epochs << "\n"
      << "repeats = " << dm.repeats << "\n"
      << "batch_size = " << dm.batch_size << "\n"
      << "lr = " << format_double(dm.lr) << "\n"
      << "ema_decay = " << format_double(dm.ema_decay) << "\n"
      << "p_mean = " << format_double(dm.p_mean) << "\n"
      << "p_std = " << format_double(dm.p_std) << "\n"
      << "sigma_min = " << format_double(dm.sigma_min) << "\n"
      << "sigma_max = " << format_double(dm.sigma_max) << "\n"
      << "rho = " << format_double(dm.rho) << "\n"
      << "steps = " << dm.steps << "\n"
      << "s_churn = " << format_double(dm.s_churn) << "\n"
      << "s_tmin = " << format_double(dm.s_tmin) << "\n"
      << "s_tmax = " << format_double(dm.s_tmax) << "\n"
      << "s_noise = " << format_double(dm.s_noise) << "\n";
  const StagesConfig& st = config.stages;
  out << "\n[stages]\n"
      << "rounds = " << st.rounds << "\n"
      << "autoencoder_epochs = " << st.autoencoder_epochs << "\n"
      << "diffusion_epochs = " << st.diffusion_epochs << "\n"
      << "decoder_regularizer = " << boolean_text(st.decoder_regularizer) << "\n"
      << "latent_weighting = " << boolean_text(st.latent_weighting) << "\n"
      << "ema = " << in_quotes(name(st.ema)) << "\n"
      << "eval_samples = " << st.eval_samples << "\n"
      << "eval_fits = " << st.eval_fits << "\n";
  const RegularizerConfig& rg = config.regularizer;
  out << "\n[regularizer]\n"
      << "weight = " << format_double(rg.weight) << "\n"
      << "samples_per_step = " << rg.samples_per_step << "\n"
      << "samples_per_epoch = " << rg.samples_per_epoch << "\n"
      << "directions = " << rg.directions << "\n"
      << "fd_step = " << format_double(rg.fd_step) << "\n"
      << "delta = " << format_double(rg.delta) << "\n"
      << "lr = " << format_double(rg.lr) << "\n"
      << "sampler_steps = " << rg.sampler_steps << "\n";
  const ScoringConfig& sc = config.scoring;
  out << "\n[scoring]\n"
      << "p_c = " << format_double(sc.r_deform.p_c) << "\n"
      << "fit = " << in_quotes(name(sc.r_deform.mode)) << "\n"
      << "top_k = " << sc.r_deform.top_k << "\n"
      << "synthetic_factor = " << sc.synthetic_factor << "\n"
      << "sigma0_factor = " << format_double(sc.sigma0_factor) << "\n"
      << "synthetic_weight = " << format_double(sc.synthetic_weight) << "\n"
      << "eta_factor = " << format_double(sc.eta_factor) << "\n"
      << "sampler_steps = " << sc.sampler_steps << "\n";
  const ImplicitConfig& im = config.implicit;
  out << "\n[implicit]\n"
      << "centroids = " << format_list(im.centroids) << "\n"
      << "radii = " << format_list(im.radii) << "\n"
      << "neighbours = " << format_list(im.neighbours) << "\n"
      << "level_widths = " << format_list(im.level_widths) << "\n"
      << "global_width = " << im.global_width << "\n"
      << "encoder_points = " << im.encoder_points << "\n"
      << "decoder_width = " << im.decoder_width << "\n"
      << "decoder_layers = " << im.decoder_layers << "\n"
      << "decoder_skip = " << im.decoder_skip << "\n"
      << "surface_points = " << im.surface_points << "\n"
      << "far_samples = " << im.far_samples << "\n"
      << "near_sigma = " << format_double(im.near_sigma) << "\n"
      << "surface_weight = " << format_double(im.surface_weight) << "\n"
      << "eikonal_weight = " << format_double(im.eikonal_weight) << "\n"
      << "normal_weight = " << format_double(im.normal_weight) << "\n"
      << "distance_weight = " << format_double(im.distance_weight) << "\n"
      << "loss = " << in_quotes(im.loss == ImplicitLoss::kSald ? "sald" : "igr") << "\n"
      << "sald_gradient_weight = " << format_double(im.sald_gradient_weight) << "\n"
      << "box_padding = " << format_double(im.box_padding) << "\n"
      << "grid_coarse = " << im.grid_coarse << "\n"
      << "grid_levels = " << im.grid_levels << "\n"
      << "min_component_fraction = " << format_double(im.min_component_fraction) << "\n"
      << "stage_grid_levels = " << im.stage_grid_levels << "\n"
      << "deform_steps = " << im.deform_steps << "\n";
  const ConditionalConfig& cg = config.conditional;
  out << "\n[conditional]\n"
      << "views = " << cg.views << "\n"
      << "view_points = " << cg.view_points << "\n"
      << "view_noise = " << format_double(cg.view_noise) << "\n"
      << "tokens = " << cg.tokens << "\n"
      << "radius = " << format_double(cg.radius) << "\n"
      << "neighbours = " << cg.neighbours << "\n"
      << "width = " << cg.width << "\n"
      << "epochs = " << cg.epochs << "\n"
      << "rounds = " << cg.rounds << "\n"
      << "round_epochs = " << cg.round_epochs << "\n"
      << "latent_weighting = " << boolean_text(cg.latent_weighting) << "\n"
      << "synthetic_factor = " << cg.synthetic_factor << "\n"
      << "synthetic_weight = " << format_double(cg.synthetic_weight) << "\n";
  return out.str();
}

bool operator==(const Config& a, const Config& b) {
  return fields(a.run) == fields(b.run) && fields(a.autoencoder) == fields(b.autoencoder) &&
         fields(a.diffusion) == fields(b.diffusion) && fields(a.stages) == fields(b.stages) &&
         fields(a.regularizer) == fields(b.regularizer) && fields(a.scoring) == fields(b.scoring) &&
         fields(a.implicit) == fields(b.implicit) && fields(a.conditional) == fields(b.conditional);
}

}  // namespace arapd::learn
