#include "learn/common/json_log.h"

#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <utility>

#include "geometry/core/error.h"

namespace arapd::learn {
namespace {

// Whether `path` exists, is non-empty and does not end with a newline: the mark of a run killed
// in the middle of a line.
bool ends_mid_line(const std::string& path) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in || in.tellg() <= 0) return false;
  in.seekg(-1, std::ios::end);
  char last = '\n';
  in.get(last);
  return in && last != '\n';
}

}  // namespace

JsonLog::JsonLog(std::string path) : path_(std::move(path)) {
  const bool cut_short = ends_mid_line(path_);
  errno = 0;
  out_.open(path_, std::ios::binary | std::ios::app);
  if (!out_) {
    const std::string reason = errno != 0 ? std::strerror(errno) : "unknown error";
    throw geometry::InputError(path_ + ": cannot open the log file for appending (" + reason + ")");
  }
  if (cut_short) out_ << '\n' << std::flush;
}

void JsonLog::write(const nlohmann::json& record) {
  if (!record.is_object()) {
    throw std::invalid_argument("JsonLog::write: a log record must be a JSON object, got " +
                                std::string(record.type_name()));
  }
  errno = 0;
  out_ << record.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) << '\n'
       << std::flush;
  if (!out_) {
    const std::string reason = errno != 0 ? std::strerror(errno) : "unknown error";
    throw geometry::OutputError("cannot write '" + path_ + "' (the log file): " + reason);
  }
}

}  // namespace arapd::learn
