#include "geometry/core/file_util.h"

#include <algorithm>
#include <atomic>
#include <cctype>
#include <filesystem>
#include <stdexcept>
#include <system_error>

#include <unistd.h>

#include "geometry/core/error.h"

namespace arapd::geometry::detail {

namespace fs = std::filesystem;

std::string lower_extension(const std::string& path) {
  std::string ext = fs::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

void require_nonempty_file(const std::string& what, const std::string& path) {
  std::error_code ec;
  const auto status = fs::status(path, ec);
  if (ec || !fs::exists(status)) throw InputError(what + ": '" + path + "' does not exist");
  if (!fs::is_regular_file(status)) throw InputError(what + ": '" + path + "' is not a file");
  if (fs::file_size(path, ec) == 0 || ec) throw InputError(what + ": '" + path + "' is empty");
}

void write_atomically(const std::string& path,
                      const std::function<bool(const std::string&)>& write) {
  static std::atomic<unsigned> counter{0};
  const fs::path target(path);
  const fs::path tmp =
      target.parent_path() / ("." + target.stem().string() + ".tmp" + std::to_string(::getpid()) +
                              "_" + std::to_string(counter++) + target.extension().string());
  bool ok = false;
  try {
    ok = write(tmp.string());
  } catch (...) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw;
  }
  std::error_code ec;
  if (!ok) {
    fs::remove(tmp, ec);
    throw std::runtime_error("cannot write '" + path + "'");
  }
  fs::rename(tmp, target, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw std::runtime_error("cannot rename temporary file onto '" + path + "': " + ec.message());
  }
}

}  // namespace arapd::geometry::detail
