#include "geometry/core/file_lock.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <string>
#include <utility>

#include "geometry/core/error.h"

namespace arapd::geometry {
namespace {

long read_pid(int fd) {
  char text[32] = {};
  const ssize_t n = ::pread(fd, text, sizeof(text) - 1, 0);
  if (n <= 0) return -1;
  char* end = nullptr;
  const long pid = std::strtol(text, &end, 10);
  return end != text && pid > 0 ? pid : -1;
}

}  // namespace

FileLock::FileLock(const std::string& path, const std::string& what, Wait wait) {
  struct stat info {};
  const bool folder = ::stat(path.c_str(), &info) == 0 && S_ISDIR(info.st_mode);
  fd_ = folder ? ::open(path.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC)
               : ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0666);
  if (fd_ < 0)
    throw InputError(what + ": cannot open the lock file '" + path + "': " + std::strerror(errno));
  int result;
  do {
    result = ::flock(fd_, LOCK_EX | (wait == Wait::kNo ? LOCK_NB : 0));
  } while (result != 0 && errno == EINTR);
  if (result != 0) {
    const int error = errno;
    const long pid = folder ? -1 : read_pid(fd_);
    ::close(fd_);
    fd_ = -1;
    if (error == EWOULDBLOCK)
      throw InputError(what + " is in use by process " +
                       (pid > 0 ? std::to_string(pid) : std::string("(unknown PID)")) + " (lock '" +
                       path + "'); wait for it to end or stop it");
    throw InputError(what + ": cannot lock '" + path + "': " + std::strerror(error));
  }
  if (folder) return;
  const std::string pid = std::to_string(::getpid()) + "\n";
  // The PID is a courtesy for the refused; a lock whose PID could not be recorded still locks.
  if (::ftruncate(fd_, 0) == 0) {
    [[maybe_unused]] const ssize_t written = ::pwrite(fd_, pid.data(), pid.size(), 0);
  }
}

FileLock::FileLock(FileLock&& other) noexcept : fd_(std::exchange(other.fd_, -1)) {}

FileLock& FileLock::operator=(FileLock&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = std::exchange(other.fd_, -1);
  }
  return *this;
}

FileLock::~FileLock() {
  if (fd_ >= 0) ::close(fd_);  // closing the last descriptor releases the flock
}

long FileLock::holder(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return -1;
  long pid = -1;
  if (::flock(fd, LOCK_EX | LOCK_NB) == 0) {
    ::flock(fd, LOCK_UN);  // free: nobody holds it
  } else if (errno == EWOULDBLOCK) {
    pid = read_pid(fd);
    if (pid <= 0) pid = 0;  // held, PID not (yet) recorded
  }
  ::close(fd);
  return pid;
}

}  // namespace arapd::geometry
