#include "geometry/core/file_util.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <system_error>

#include "geometry/core/error.h"

namespace arapd::geometry {
namespace fs = std::filesystem;
namespace {

std::string reason(int error) {
  return error != 0 ? std::strerror(error) : "unknown error";
}

// A hidden name beside `target`, unique per process and call, keeping the extension so that a
// reader that dispatches on it could open it.
fs::path temporary_beside(const fs::path& target) {
  static std::atomic<unsigned> counter{0};
  return target.parent_path() /
         ("." + target.stem().string() + ".tmp" + std::to_string(::getpid()) + "_" +
          std::to_string(counter++) + target.extension().string());
}

// Writes all of `bytes` to a new file `path` and syncs it; returns 0 or the errno of the first
// failure (the file may then exist, partly written).
int write_and_sync(const fs::path& path, std::string_view bytes) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
  if (fd < 0) return errno;
  int error = 0;
  const char* data = bytes.data();
  std::size_t left = bytes.size();
  while (left > 0 && error == 0) {
    const ssize_t n = ::write(fd, data, left);
    if (n < 0) {
      if (errno != EINTR) error = errno;
    } else {
      data += n;
      left -= static_cast<std::size_t>(n);
    }
  }
  if (error == 0 && ::fsync(fd) != 0) error = errno;
  if (::close(fd) != 0 && error == 0) error = errno;
  return error;
}

}  // namespace

void write_file_atomically(const std::string& path, std::string_view bytes) {
  const fs::path target(path);
  const fs::path tmp = temporary_beside(target);
  int error = write_and_sync(tmp, bytes);
  if (error == 0 && ::rename(tmp.c_str(), target.c_str()) != 0) error = errno;
  if (error != 0) {
    std::error_code ignored;
    fs::remove(tmp, ignored);
    throw OutputError("cannot write '" + path + "': " + reason(error));
  }
}

void write_file_atomically(const std::string& path,
                           const std::function<void(std::ostream&)>& write) {
  std::ostringstream out(std::ios::binary);
  write(out);
  if (!out) throw OutputError("cannot write '" + path + "': the writer failed");
  write_file_atomically(path, out.str());
}

std::string read_file_bytes(const std::string& path) {
  errno = 0;
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError("cannot read '" + path + "': " + reason(errno));
  std::ostringstream bytes(std::ios::binary);
  bytes << in.rdbuf();
  if (in.bad()) throw InputError("cannot read '" + path + "': " + reason(errno));
  return std::move(bytes).str();
}

namespace detail {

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
  // A file that exists but cannot be opened (no permission) would otherwise reach a parser and
  // be reported as malformed.
  errno = 0;
  if (!std::ifstream(path, std::ios::binary))
    throw InputError(what + ": cannot read '" + path + "': " + reason(errno));
}

}  // namespace detail
}  // namespace arapd::geometry
