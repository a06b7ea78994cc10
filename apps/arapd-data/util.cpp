// Helpers shared by the arapd-data subcommands: output-folder checks, shape lists and the
// format detection of `import --format auto`.
#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "commands.h"
#include "geometry/core/error.h"

namespace arapd::data {

namespace fs = std::filesystem;
using geometry::InputError;

namespace {

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return {};
  return s.substr(b, s.find_last_not_of(" \t\r\n") - b + 1);
}

std::int64_t parse_index(const std::string& option, const std::string& text, std::int64_t count) {
  std::size_t used = 0;
  long long value = -1;
  try {
    value = std::stoll(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != text.size() || text.empty() || value < 0) {
    throw InputError(option + ": '" + text + "' is not a shape index (expected 'all' or " +
                     "comma-separated indices and ranges such as 0,3,5-9)");
  }
  if (value >= count) {
    throw InputError(option + ": shape " + text + " is out of range; the collection has " +
                     std::to_string(count) + " shapes (0.." + std::to_string(count - 1) + ")");
  }
  return value;
}

}  // namespace

void check_output_folder(const std::string& option, const std::string& path, bool overwrite,
                         const std::string& input) {
  if (path.empty()) throw InputError(option + ": expected a folder path, got an empty string");
  std::error_code ec;
  const fs::path p(path);
  if (!fs::exists(p, ec)) return;
  if (!fs::is_directory(p, ec)) {
    throw InputError(option + ": '" + path + "' exists and is not a folder");
  }
  if (!input.empty() && fs::exists(input, ec) && fs::equivalent(p, input, ec)) {
    throw InputError(option + ": '" + path + "' is the input folder itself; choose another");
  }
  if (!overwrite && !fs::is_empty(p, ec)) {
    throw InputError(option + ": '" + path +
                     "' exists and is not empty; pass --overwrite to replace it");
  }
}

ParentFolders::ParentFolders(const std::string& path) {
  fs::path parent = fs::absolute(fs::path(path)).lexically_normal().parent_path();
  std::vector<fs::path> missing;
  for (fs::path p = parent; !p.empty() && !fs::exists(p); p = p.parent_path()) {
    missing.push_back(p);
    if (p == p.root_path()) break;
  }
  for (auto it = missing.rbegin(); it != missing.rend(); ++it) {
    std::error_code ec;
    if (!fs::create_directory(*it, ec) && ec) {
      throw std::runtime_error("cannot create folder '" + it->string() + "': " + ec.message());
    }
    created_.push_back(it->string());
  }
}

ParentFolders::~ParentFolders() {
  if (keep_) return;
  for (auto it = created_.rbegin(); it != created_.rend(); ++it) {
    std::error_code ec;
    if (fs::is_empty(*it, ec)) fs::remove(*it, ec);
  }
}

std::vector<std::int64_t> parse_shape_list(const std::string& option, const std::string& text,
                                           std::int64_t count) {
  std::vector<std::int64_t> out;
  if (trim(text) == "all") {
    for (std::int64_t i = 0; i < count; ++i) out.push_back(i);
    return out;
  }
  std::set<std::int64_t> seen;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    item = trim(item);
    if (item.empty()) continue;
    const auto dash = item.find('-', 1);
    std::int64_t lo, hi;
    if (dash == std::string::npos) {
      lo = hi = parse_index(option, item, count);
    } else {
      lo = parse_index(option, trim(item.substr(0, dash)), count);
      hi = parse_index(option, trim(item.substr(dash + 1)), count);
      if (hi < lo) {
        throw InputError(option + ": range '" + item +
                         "' is empty (expected low-high, low <= high)");
      }
    }
    for (std::int64_t i = lo; i <= hi; ++i) {
      if (seen.insert(i).second) out.push_back(i);
    }
  }
  if (out.empty()) throw InputError(option + ": '" + text + "' selects no shapes");
  return out;
}

bool ply_has_faces(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError("'" + path + "': cannot open the file");
  std::string line;
  if (!std::getline(in, line) || trim(line) != "ply") {
    throw InputError("'" + path + "': not a PLY file (the first line is not 'ply')");
  }
  // The header is ASCII in every PLY variant and ends with "end_header".
  for (int lines = 0; std::getline(in, line) && lines < 10000; ++lines) {
    std::istringstream words(line);
    std::string keyword, element;
    long long n = 0;
    words >> keyword;
    if (keyword == "end_header") return false;
    if (keyword == "element" && (words >> element >> n) && element == "face") return n > 0;
  }
  throw InputError("'" + path + "': truncated PLY header (no 'end_header' line)");
}

std::string detect_import_format(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError("--in: '" + path + "' does not exist");
  if (!fs::is_directory(path, ec)) {
    const std::string ext = lower(fs::path(path).extension().string());
    if (ext == ".npy") return "npy";
    if (ext == ".md2") return "md2";
    throw InputError("--in: cannot tell the format of '" + path +
                     "' (expected a folder of meshes or point clouds, a .npy or a .md2 file); "
                     "pass --format");
  }
  std::vector<std::string> meshes, clouds, plys;  // file names by what their extension says
  for (const auto& entry : fs::directory_iterator(path)) {
    const std::string name = entry.path().filename().string();
    if (name.empty() || name[0] == '.' || !entry.is_regular_file()) continue;
    const std::string ext = lower(entry.path().extension().string());
    if (ext == ".obj" || ext == ".off") meshes.push_back(name);
    if (ext == ".xyz") clouds.push_back(name);
    if (ext == ".ply") plys.push_back(name);
  }
  if (meshes.empty() && clouds.empty() && plys.empty()) {
    throw InputError("--in: '" + path + "' holds no .obj, .off, .ply or .xyz files");
  }
  if (!meshes.empty() && !clouds.empty()) {
    throw InputError("--in: '" + path + "' mixes meshes ('" + meshes.front() +
                     "') and point clouds ('" + clouds.front() + "'); pass --format");
  }
  if (!meshes.empty()) return "obj-folder";
  if (!clouds.empty()) return "points";
  // Only PLY files: the first by name decides (a face element with faces: meshes).
  std::sort(plys.begin(), plys.end());
  const std::string first = (fs::path(path) / plys.front()).string();
  return ply_has_faces(first) ? "obj-folder" : "points";
}

int parse_axis(const std::string& option, const std::string& axis) {
  const std::string a = lower(trim(axis));
  if (a == "x") return 0;
  if (a == "y") return 1;
  if (a == "z") return 2;
  throw InputError(option + ": '" + axis + "' is not an axis (expected x, y or z)");
}

}  // namespace arapd::data
