#pragma once
// File I/O helpers: extension checks and writes that leave a file whole or not at all.

#include <functional>
#include <iosfwd>
#include <string>
#include <string_view>

namespace arapd::geometry {

// Writes `bytes` to `path` whole or not at all: into a temporary file in the same folder (a
// hidden name that keeps the extension), checked at every write, flushed to disk (fsync), then
// renamed over `path`. On any failure the temporary file is removed and an OutputError names
// `path` and the system's reason ("No space left on device", "Read-only file system").
void write_file_atomically(const std::string& path, std::string_view bytes);

// The same for the text or bytes that `write` puts into a stream. The stream is in memory, so a
// writer cannot leave a half-written file behind however it fails; what it throws propagates and
// nothing is written.
void write_file_atomically(const std::string& path,
                           const std::function<void(std::ostream&)>& write);

// The bytes of `path`; InputError naming it (and the reason) when it cannot be read.
std::string read_file_bytes(const std::string& path);

namespace detail {

// Lower-case extension including the dot ("" when there is none).
std::string lower_extension(const std::string& path);

// Throws InputError("<what>: '<path>' ...") when the file is missing, not a regular file or
// empty, or cannot be opened for reading (the reason named).
void require_nonempty_file(const std::string& what, const std::string& path);

}  // namespace detail
}  // namespace arapd::geometry
