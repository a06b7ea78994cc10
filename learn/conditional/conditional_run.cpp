#include "learn/conditional/conditional_run.h"

#include <nlohmann/json.hpp>

#include "geometry/core/error.h"
#include "geometry/core/file_util.h"

namespace arapd::learn {
namespace fs = std::filesystem;
using geometry::InputError;

namespace {

std::uint64_t fnv1a(const std::string& bytes) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (unsigned char b : bytes) h = (h ^ b) * 0x100000001b3ULL;
  return h;
}

nlohmann::json read_json(const fs::path& path) {
  if (!fs::is_regular_file(path)) throw InputError("'" + path.string() + "' does not exist");
  try {
    return nlohmann::json::parse(geometry::read_file_bytes(path.string()));
  } catch (const nlohmann::json::exception& e) {
    throw InputError("'" + path.string() + "' is not valid JSON (" + e.what() + ")");
  }
}

}  // namespace

BaseCheckpoint identify(const std::string& path) {
  const std::string bytes = geometry::read_file_bytes(path);
  BaseCheckpoint b;
  b.path = path;
  b.name = fs::path(path).stem().string();
  b.bytes = bytes.size();
  b.hash = fnv1a(bytes);
  return b;
}

BaseCheckpoint read_base_checkpoint(const ConditionalRunFolder& folder) {
  const nlohmann::json info = read_json(folder.info());
  try {
    BaseCheckpoint b;
    b.name = info.at("base_checkpoint").get<std::string>();
    b.path = (folder.run / "checkpoints" / (b.name + ".pt")).string();
    b.bytes = info.at("base_bytes").get<std::uintmax_t>();
    b.hash = std::stoull(info.at("base_fnv1a").get<std::string>(), nullptr, 16);
    return b;
  } catch (const std::exception& e) {
    throw InputError("'" + folder.info().string() +
                     "': lacks base_checkpoint, base_bytes or base_fnv1a (" + e.what() + ")");
  }
}

void check_base_unchanged(const ConditionalRunFolder& folder, const BaseCheckpoint& recorded) {
  const std::string retrain = "; train a new conditional model: remove '" + folder.root().string() +
                              "' and run arapd-train --stage conditional --run " +
                              folder.run.string();
  if (!fs::is_regular_file(recorded.path))
    throw InputError("the conditional model of '" + folder.run.string() + "' was trained on " +
                     recorded.path + ", which no longer exists" + retrain);
  const BaseCheckpoint now = identify(recorded.path);
  if (now.bytes != recorded.bytes || now.hash != recorded.hash)
    throw InputError("the conditional model of '" + folder.run.string() + "' was trained on " +
                     recorded.path + ", which has changed since (the run trained on)" + retrain);
}

std::string run_data_dir(const ConditionalRunFolder& folder) {
  const nlohmann::json info = read_json(folder.run / "run.json");
  const std::string data = info.value("data", "");
  if (data.empty())
    throw InputError("'" + (folder.run / "run.json").string() + "' names no data folder");
  return data;
}

}  // namespace arapd::learn
