#include "learn/evaluation/report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include <nlohmann/json.hpp>

namespace arapd::learn {
namespace fs = std::filesystem;

std::string fixed(double value, int digits) {
  char text[64];
  std::snprintf(text, sizeof text, "%.*f", digits, value);
  return text;
}

double report_scale(const Evaluation& evaluation, const std::string& metric) {
  if (!evaluation.paper_units) return 1.0;
  if (metric == "e_r" || metric == "e_r_opt" || metric == "e_r_max" || metric == "e_t" ||
      metric == "e_t_test")
    return 1000.0;
  if (metric == "d_W" || metric == "d_W_train" || metric == "d_n") return 100.0;
  return 1.0;
}

std::string report_unit(const Evaluation& evaluation, const std::string& metric) {
  if (metric == "pearson" || metric == "spearman") return "";
  if (!evaluation.paper_units) return evaluation.units;
  return report_scale(evaluation, metric) == 1000.0 ? "mm" : "cm";
}

namespace {

std::string cell(const Metric& m, double scale) {
  if (!m.available) return "n/a";
  char text[64];
  std::snprintf(text, sizeof text, "%.3g", m.value * scale);
  return text;
}

std::string run_name(const std::string& run_dir) {
  fs::path path(run_dir);
  if (path.filename().empty()) path = path.parent_path();
  return path.filename().string();
}

void pad(std::ostringstream& out, const std::string& text, std::size_t width, bool left = false) {
  if (left) out << text;
  for (std::size_t i = text.size(); i < width; ++i) out << ' ';
  if (!left) out << text;
}

}  // namespace

std::string format_table(const std::vector<Evaluation>& evaluations) {
  std::ostringstream out;
  if (evaluations.empty()) return "";
  const Evaluation& head = evaluations.front();
  const char* keys[] = {"e_r", "e_r_opt", "e_t", "d_W", "d_W_train", "d_n"};
  const char* labels[] = {"e_r", "e_r opt", "e_t", "d_W", "d_W train", "d_n"};
  constexpr int kColumns = 6;
  std::vector<std::string> header = {"run"};
  for (int k = 0; k < kColumns; ++k)
    header.push_back(std::string(labels[k]) + " (" + report_unit(head, keys[k]) + ")");
  header.push_back("corr P/S");
  std::vector<std::vector<std::string>> rows;
  for (const Evaluation& ev : evaluations) {
    const bool same_units = ev.units == head.units;
    std::vector<std::string> row = {run_name(ev.run_dir) + " [" + ev.checkpoint + "]"};
    const Metric* metrics[] = {&ev.e_r, &ev.e_r_opt, &ev.e_t, &ev.d_w, &ev.d_w_train, &ev.d_n};
    for (int k = 0; k < kColumns; ++k) {
      std::string text = cell(*metrics[k], report_scale(ev, keys[k]));
      if (!same_units && metrics[k]->available) text += " " + report_unit(ev, keys[k]);
      row.push_back(text);
    }
    row.push_back(ev.pearson.available
                      ? fixed(ev.pearson.value, 2) + "/" + fixed(ev.spearman.value, 2)
                      : "n/a");
    rows.push_back(row);
  }
  std::vector<std::size_t> width(header.size());
  for (std::size_t c = 0; c < header.size(); ++c) {
    width[c] = header[c].size();
    for (const auto& row : rows) width[c] = std::max(width[c], row[c].size());
  }
  auto line = [&](const std::vector<std::string>& cells) {
    for (std::size_t c = 0; c < cells.size(); ++c) {
      if (c > 0) out << "  ";
      pad(out, cells[c], width[c], c == 0);
    }
    out << "\n";
  };
  line(header);
  std::size_t total = 2 * (header.size() - 1);
  for (std::size_t w : width) total += w;
  out << std::string(total, '-') << "\n";
  for (const auto& row : rows) line(row);
  // What the numbers are: the protocol in one place under the table.
  out << "N = " << head.samples << " samples (seed " << head.seed << ") for d_W and d_n; e_t and "
      << "corr (Pearson/Spearman of r_deform with e_t) over the first " << head.et_samples << ".\n";
  for (const Evaluation& ev : evaluations)
    if (ev.d_w.available)
      out << run_name(ev.run_dir) << ": d_W against " << ev.reference_shapes
          << " fresh shapes of the family's generator (seed " << ev.reference_seed
          << "), d_W train against the " << ev.train_shapes << " training shapes\n";
  for (const Evaluation& ev : evaluations)
    out << run_name(ev.run_dir) << ": checkpoint " << ev.checkpoint << ", " << ev.train_shapes
        << " training shapes, e_r over " << ev.test_shapes << " test shapes, data " << ev.data_dir
        << "\n";
  for (const Evaluation& ev : evaluations)
    if (ev.e_r_max.available)
      out << run_name(ev.run_dir)
          << (ev.implicit ? ": largest distance of a test point to its reconstruction "
                          : ": largest vertex error of e_r's reconstructions ")
          << fixed(ev.e_r_max.value * report_scale(ev, "e_r_max"), 1) << " "
          << report_unit(ev, "e_r_max") << "\n";
  for (const Evaluation& ev : evaluations)
    if (ev.implicit)
      out << run_name(ev.run_dir)
          << ": surfaces with one closed genus-0 component: " << ev.genus0_reconstructions << " of "
          << ev.test_shapes << " test reconstructions, " << ev.genus0_surfaces << " of "
          << ev.samples << " samples (" << ev.empty_surfaces << " empty; meshed at "
          << ev.grid_samples << "^3)"
          << (ev.min_component_fraction > 0
                  ? "; meshing removed " + std::to_string(ev.dropped_test_components) +
                        " (test) / " + std::to_string(ev.dropped_sample_components) +
                        " (samples) components under " + fixed(100 * ev.min_component_fraction, 1) +
                        "% of the largest's area"
                  : std::string())
          << "\n";
  for (const Evaluation& ev : evaluations)
    if (ev.e_t_test.available)
      out << run_name(ev.run_dir) << ": e_t of the " << ev.e_t_test.count
          << " real test shapes (same fit): "
          << fixed(ev.e_t_test.value * report_scale(ev, "e_t"), 2) << " " << report_unit(ev, "e_t")
          << "\n";
  if (!head.paper_units)
    out << "units: the data's (\"" << head.units
        << "\"; mm/cm are used only for datasets in metres).\n";
  for (const Evaluation& ev : evaluations) {
    if (ev.pc_sweep.empty()) continue;
    out << run_name(ev.run_dir) << ": corr (Pearson/Spearman) against r_deform's p_c:";
    for (const auto& c : ev.pc_sweep)
      out << " " << fixed(c.p_c, 0) << ": " << fixed(c.pearson, 2) << "/" << fixed(c.spearman, 2);
    out << "\n";
  }
  for (const Evaluation& ev : evaluations) {
    const std::pair<const char*, const Metric*> notes[] = {
        {"e_r", &ev.e_r}, {"e_t", &ev.e_t}, {"d_W", &ev.d_w}, {"corr", &ev.pearson}};
    for (const auto& [name, metric] : notes)
      if (!metric->available)
        out << run_name(ev.run_dir) << ": " << name << " n/a: " << metric->reason << "\n";
  }
  return out.str();
}

namespace {
// Fig. 4(b)'s sweep: [{"p_c", "pearson", "spearman"}], null where a correlation is undefined.
nlohmann::json pc_sweep_json(const Evaluation& ev) {
  nlohmann::json sweep = nlohmann::json::array();
  auto value = [](double x) {
    return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json();
  };
  for (const auto& c : ev.pc_sweep)
    sweep.push_back(
        {{"p_c", c.p_c}, {"pearson", value(c.pearson)}, {"spearman", value(c.spearman)}});
  return sweep;
}
}  // namespace

std::string evaluation_json(const std::vector<Evaluation>& evaluations,
                            const EvaluateOptions& options) {
  using nlohmann::json;
  json runs = json::array();
  for (const Evaluation& ev : evaluations) {
    json metrics;
    const std::pair<const char*, const Metric*> all[] = {
        {"e_r", &ev.e_r},         {"e_r_opt", &ev.e_r_opt},     {"e_t", &ev.e_t},
        {"d_W", &ev.d_w},         {"d_W_train", &ev.d_w_train}, {"d_n", &ev.d_n},
        {"pearson", &ev.pearson}, {"spearman", &ev.spearman},   {"e_t_test", &ev.e_t_test},
        {"e_r_max", &ev.e_r_max}};
    for (const auto& [name, m] : all) {
      json entry = {{"available", m->available},
                    {"count", m->count},
                    {"seconds", m->seconds},
                    {"unit", report_unit(ev, name)}};
      if (m->available) {
        entry["value"] = m->value * report_scale(ev, name);
        entry["value_data_units"] = m->value;
      } else {
        entry["value"] = nullptr;
        entry["reason"] = m->reason;
      }
      metrics[name] = entry;
    }
    runs.push_back({
        {"run", ev.run_dir},
        {"data", ev.data_dir},
        {"checkpoint", ev.checkpoint},
        {"checkpoint_provenance",
         {{"path", ev.provenance.path},
          {"bytes", ev.provenance.bytes},
          {"modified_utc", ev.provenance.modified_utc},
          {"phase", ev.provenance.phase},
          {"round", ev.provenance.round},
          {"epoch", ev.provenance.epoch},
          {"step", ev.provenance.step}}},
        {"backend", ev.backend},
        {"units", {{"data", ev.units}, {"paper_units", ev.paper_units}}},
        {"samples", ev.samples},
        {"et_samples", ev.et_samples},
        {"seed", ev.seed},
        {"reference", {{"shapes", ev.reference_shapes}, {"seed", ev.reference_seed}}},
        {"counts",
         {{"train", ev.train_shapes}, {"test", ev.test_shapes}, {"vertices", ev.vertices}}},
        {"metrics", metrics},
        {"implicit",
         ev.implicit
             ? json{{"points_per_shape", ev.vertices},
                    {"genus0_surfaces", ev.genus0_surfaces},
                    {"genus0_test_reconstructions", ev.genus0_reconstructions},
                    {"min_component_fraction", ev.min_component_fraction},
                    {"grid_levels", ev.grid_levels},
                    {"grid_samples_per_axis", ev.grid_samples},
                    {"dropped_sample_components", ev.dropped_sample_components},
                    {"dropped_test_components", ev.dropped_test_components},
                    {"empty_surfaces", ev.empty_surfaces},
                    {"r_deform_gated", ev.r_deform_gated},
                    {"empty_test_reconstructions", ev.empty_reconstructions},
                    {"decoder_evaluations", ev.decoder_evaluations},
                    {"e_r",
                     "mean exact distance from the test points to the reconstructed surface"}}
             : json()},
        {"optimize_lr_latent_units", ev.optimize_lr},
        {"pc_sweep", pc_sweep_json(ev)},
        {"seconds",
         {{"load", ev.load_seconds},
          {"sample", ev.sample_seconds},
          {"e_r", ev.e_r.seconds},
          {"e_r_opt", ev.e_r_opt.seconds},
          {"d_W", ev.d_w.seconds},
          {"d_W_train", ev.d_w_train.seconds},
          {"d_W_reference_draw", ev.reference_seconds},
          {"d_W_cost_matrix", ev.cost_matrix_seconds},
          {"d_W_ot", ev.ot_seconds},
          {"d_n", ev.d_n.seconds},
          {"e_t", ev.e_t.seconds},
          {"e_t_per_fit", ev.seconds_per_fit},
          {"r_deform", ev.r_deform_seconds},
          {"total", ev.seconds}}},
        {"per_shape",
         {{"d_n_data_units", ev.d_n_per_shape},
          {"e_t_data_units", ev.e_t_per_shape},
          {"r_deform_data_units", ev.r_deform},
          {"fit_iterations", ev.fit_iterations}}},
    });
  }
  const json root = {
      {"tool", "arapd-eval"},
      {"format_version", 1},
      {"options",
       {{"samples", options.samples},
        {"et_samples", options.et_samples},
        {"seed", options.seed},
        {"checkpoint", options.checkpoint},
        {"gpu_backend", gpu::backend_kind_name(options.gpu_backend)},
        {"sampler_steps", options.sampler_steps},
        {"optimize_iterations", options.optimize_iterations},
        {"optimize_lr_relative", options.optimize_lr},
        {"fit",
         {{"max_iterations", options.fit.max_iterations},
          {"lambda", options.fit.lambda},
          {"balance_rounds", options.fit.balance_rounds},
          {"tolerance", options.fit.tolerance}}},
        {"threads", options.threads}}},
      {"runs", runs},
  };
  return root.dump(2) + "\n";
}

}  // namespace arapd::learn
