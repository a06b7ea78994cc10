#pragma once
// An exclusive lock on a file for the life of an object: flock(2), so the kernel drops it when
// the process ends however it ends (kill -9 included) and a stale lock cannot outlive its holder.
// The file holds the holder's PID, so that a refused process can name it.

#include <string>

namespace arapd::geometry {

class FileLock {
 public:
  enum class Wait { kNo, kYes };

  // Locks `path` (a file, created when missing in an existing folder; or a folder, which is then
  // locked itself and records no PID). Wait::kNo: when another process holds the lock, throws
  // InputError "<what> is in use by process <pid>". Wait::kYes blocks until the lock is free.
  FileLock(const std::string& path, const std::string& what, Wait wait = Wait::kNo);
  FileLock(FileLock&& other) noexcept;
  FileLock& operator=(FileLock&& other) noexcept;
  FileLock(const FileLock&) = delete;
  FileLock& operator=(const FileLock&) = delete;
  ~FileLock();

  // The PID recorded in `path` by the process holding its lock: -1 when nobody holds it (or the
  // file is missing), 0 when it is held and no PID is recorded. It probes by taking the lock for
  // an instant, so call it only to explain a refusal, never as a check before locking.
  static long holder(const std::string& path);

 private:
  int fd_ = -1;
};

}  // namespace arapd::geometry
