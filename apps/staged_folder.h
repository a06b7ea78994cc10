#pragma once
// An output folder that appears whole or not at all (docs/reliability.md): a program writes into
// a hidden sibling ".<name>.tmp-<program>" and renames it onto --out at the end; on an error
// (or a kill: the next run clears the sibling) nothing is left at --out.
#include <filesystem>
#include <string>

#include "geometry/core/error.h"

namespace arapd::apps {

// The cheap check before any work: --out is absent, an empty folder, or `overwrite` is set.
inline void check_output_folder(const std::string& out, bool overwrite) {
  namespace fs = std::filesystem;
  if (fs::exists(out) && !overwrite && !(fs::is_directory(out) && fs::is_empty(out)))
    throw geometry::InputError("--out '" + out + "' exists and is not empty (use --overwrite)");
}

class StagedFolder {
 public:
  StagedFolder(const std::string& out, const std::string& program) : out_(out) {
    namespace fs = std::filesystem;
    const fs::path parent = fs::absolute(out_).parent_path();
    fs::create_directories(parent);
    path_ = parent / ("." + out_.filename().string() + ".tmp-" + program);
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  StagedFolder(const StagedFolder&) = delete;
  StagedFolder& operator=(const StagedFolder&) = delete;
  // Removes the staging folder unless commit() moved it onto --out.
  ~StagedFolder() {
    if (committed_) return;
    std::error_code ignored;
    std::filesystem::remove_all(path_, ignored);
  }

  const std::filesystem::path& path() const { return path_; }
  // Replaces --out (an old folder is removed) by what was written.
  void commit() {
    namespace fs = std::filesystem;
    if (fs::exists(out_)) fs::remove_all(out_);
    fs::rename(path_, out_);
    committed_ = true;
  }

 private:
  std::filesystem::path out_, path_;
  bool committed_ = false;
};

}  // namespace arapd::apps
