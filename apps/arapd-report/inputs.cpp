#include "apps/arapd-report/inputs.h"

#include <algorithm>
#include <fstream>
#include <sstream>

#include "geometry/core/error.h"

namespace arapd::apps::report {
namespace fs = std::filesystem;
using geometry::InputError;

namespace {

std::string read_text(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

// A JSON file, or null when it is absent; InputError naming it when it does not parse.
nlohmann::json read_json_file(const fs::path& path) {
  if (!fs::is_regular_file(path)) return nullptr;
  try {
    return nlohmann::json::parse(read_text(path));
  } catch (const nlohmann::json::exception& e) {
    throw InputError("'" + path.string() + "' is not valid JSON: " + e.what());
  }
}

}  // namespace

LogRead read_log(const fs::path& path) {
  LogRead log;
  std::ifstream in(path, std::ios::binary);
  if (!in) return log;
  const std::string text = read_text(path);
  std::size_t start = 0;
  int number = 0;
  while (start < text.size()) {
    std::size_t end = text.find('\n', start);
    const bool last = end == std::string::npos;
    if (last) end = text.size();
    const std::string line = text.substr(start, end - start);
    ++number;
    start = end + 1;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    try {
      nlohmann::json value = nlohmann::json::parse(line);
      if (!value.is_object()) throw std::runtime_error("not a JSON object");
      log.lines.push_back(std::move(value));
    } catch (const std::exception&) {
      log.notes.push_back(path.filename().string() + " line " + std::to_string(number) +
                          (last ? " (the last, no newline: truncated?)" : "") +
                          " is not a JSON object; skipped");
    }
  }
  return log;
}

fs::path run_data_dir(const fs::path& run) {
  const nlohmann::json info = read_json_file(run / "run.json");
  if (info.is_object() && info.contains("data") && info["data"].is_string())
    return fs::path(info["data"].get<std::string>());
  return {};
}

std::optional<Dataset> read_dataset(const fs::path& dir, std::vector<std::string>& notes) {
  if (dir.empty()) {
    notes.push_back("no dataset folder: run.json names none and --data was not given");
    return std::nullopt;
  }
  try {
    Dataset data;
    data.dir = dir;
    data.collection = geometry::read_shape_collection(dir.string());
    const std::string& units = data.collection.manifest.units;
    if (units == "m") {
      data.length_scale = 1000.0;
      data.length_unit = "mm";
    } else {
      data.length_unit = units;
    }
    return data;
  } catch (const std::exception& e) {
    notes.push_back("the dataset '" + dir.string() +
                    "' could not be read (nearest training shapes, interpolation ends and the "
                    "data summary are left out): " +
                    e.what());
    return std::nullopt;
  }
}

nlohmann::json dataset_summary(const Dataset& data) {
  const geometry::ShapeCollection& c = data.collection;
  return {{"path", data.dir.string()},
          {"name", c.manifest.name},
          {"kind", c.manifest.kind == geometry::CollectionKind::kMesh ? "mesh" : "points"},
          {"family", c.manifest.family},
          {"units", c.manifest.units},
          {"source", c.manifest.source},
          {"shapes", c.shapes.num_shapes},
          {"points_per_shape", c.shapes.num_points},
          {"faces", c.template_mesh.F.rows()},
          {"parameters", c.manifest.parameter_names.size()},
          {"train", c.split.train.size()},
          {"test", c.split.test.size()}};
}

nlohmann::json read_run(const fs::path& run, const Dataset* data) {
  if (!fs::is_directory(run))
    throw InputError("--run '" + run.string() + "' does not exist or is not a folder");
  if (!fs::is_regular_file(run / "config.toml") && !fs::is_regular_file(run / "run.json"))
    throw InputError("--run '" + run.string() +
                     "' is not a run folder of arapd-train: no config.toml and no run.json");
  nlohmann::json out;
  fs::path name = run;
  if (!name.has_filename()) name = name.parent_path();
  out["name"] = name.filename().string();
  out["path"] = fs::absolute(run).lexically_normal().string();
  out["run"] = read_json_file(run / "run.json");
  out["config"] = fs::is_regular_file(run / "config.toml") ? read_text(run / "config.toml") : "";
  LogRead log = read_log(run / "log.jsonl");
  out["log"] = std::move(log.lines);
  out["log_notes"] = log.notes;
  if (!fs::is_regular_file(run / "log.jsonl"))
    out["log_notes"].push_back("no log.jsonl in the run folder");
  std::vector<std::string> checkpoints;
  if (fs::is_directory(run / "checkpoints"))
    for (const auto& entry : fs::directory_iterator(run / "checkpoints"))
      if (entry.is_regular_file() && entry.path().extension() == ".pt")
        checkpoints.push_back(entry.path().filename().string());
  std::sort(checkpoints.begin(), checkpoints.end());
  out["checkpoints"] = checkpoints;
  out["data"] = data ? dataset_summary(*data) : nlohmann::json(nullptr);
  return out;
}

nlohmann::json read_eval(const fs::path& path) {
  if (!fs::is_regular_file(path))
    throw InputError("--eval '" + path.string() + "' does not exist (arapd-eval --json writes it)");
  nlohmann::json eval = read_json_file(path);
  if (!eval.is_object() || !eval.contains("runs") || !eval["runs"].is_array())
    throw InputError("--eval '" + path.string() +
                     "' has no \"runs\" array: expected the JSON of arapd-eval --json");
  eval["file"] = fs::absolute(path).lexically_normal().string();
  return eval;
}

}  // namespace arapd::apps::report
