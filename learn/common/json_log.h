#pragma once
// Training metrics as JSON lines (DESIGN.md section 6: RUN/log.jsonl), one object per line so a
// run can be followed with `tail -f` and read back line by line. Each line is flushed as it is
// written, so a killed run (DESIGN.md section 7) loses at most the line being written; a resumed
// run appends to the same file.
//
// Non-finite doubles have no JSON spelling: nlohmann::json writes NaN and +-Inf as `null`, so a
// NaN loss logs as `"loss": null` and the line stays valid JSON.

#include <fstream>
#include <string>

#include <nlohmann/json.hpp>

namespace arapd::learn {

class JsonLog {
 public:
  // Opens `path` for appending, creating it if missing (the folder must exist). An unopenable
  // path is a geometry::InputError naming it. A last line cut short by a killed run is ended
  // first, so that the first new record starts on a line of its own.
  explicit JsonLog(std::string path);

  // Appends `record` (a JSON object) as one line and flushes it. Strings that are not valid
  // UTF-8 are written with U+FFFD in place of the bad bytes rather than losing the record.
  // Throws std::invalid_argument for a non-object and geometry::OutputError naming the file when
  // the write fails (a full disk).
  void write(const nlohmann::json& record);

  const std::string& path() const { return path_; }

 private:
  std::string path_;
  std::ofstream out_;
};

}  // namespace arapd::learn
