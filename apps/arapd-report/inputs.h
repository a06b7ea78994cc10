#pragma once
// Reading what the programs wrote, for the report: a run folder of arapd-train (config.toml,
// run.json, log.jsonl, checkpoints/), its dataset folder, arapd-eval's --json. Files are the
// interface (docs/training.md, docs/evaluation.md); nothing here links the learn/ layer.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "geometry/collection/shape_collection.h"

namespace arapd::apps::report {

// log.jsonl read line by line: lines that do not parse (a run killed mid-write leaves a
// truncated last line) are skipped and named in notes, so the rest still plots.
struct LogRead {
  nlohmann::json lines = nlohmann::json::array();  // the parsed JSON objects, in file order
  std::vector<std::string> notes;                  // one per skipped line
};
LogRead read_log(const std::filesystem::path& path);

// The dataset a run trained on, with the length unit the report shows: millimetres for data in
// metres (as arapd-eval's e_r), else the data's own units.
struct Dataset {
  std::filesystem::path dir;
  geometry::ShapeCollection collection;
  double length_scale = 1.0;  // report length = length_scale * data length
  std::string length_unit;    // "mm", or the manifest's units
};
// Reads dir as a dataset folder; std::nullopt (and a note) when it is missing or unreadable,
// so a report can still show what the run folder holds.
std::optional<Dataset> read_dataset(const std::filesystem::path& dir,
                                    std::vector<std::string>& notes);

// The report's description of a run folder: {"name", "path", "run" (run.json), "config" (the
// text of config.toml), "log" (LogRead::lines), "log_notes", "checkpoints" (file names),
// "data" (the dataset summary, or null)}. Throws InputError naming the folder when it is not a
// run folder (no config.toml and no run.json).
nlohmann::json read_run(const std::filesystem::path& run, const Dataset* data);

// The "data" summary of a dataset: manifest fields, shape and vertex counts, split sizes.
nlohmann::json dataset_summary(const Dataset& data);

// arapd-eval's --json file (format_version 1, "runs": [...]). Throws InputError naming the
// file when it is missing, not JSON, or has no "runs" array.
nlohmann::json read_eval(const std::filesystem::path& path);

// The data folder a run recorded in run.json ("data"), or an empty path.
std::filesystem::path run_data_dir(const std::filesystem::path& run);

}  // namespace arapd::apps::report
