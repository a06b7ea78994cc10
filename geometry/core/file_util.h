#pragma once
// Internal helpers for file I/O in arapd_geometry: extension checks and atomic writes.

#include <functional>
#include <string>

namespace arapd::geometry::detail {

// Lower-case extension including the dot ("" when there is none).
std::string lower_extension(const std::string& path);

// Throws InputError("<what>: '<path>' ...") when the file is missing, not a regular file or
// empty.
void require_nonempty_file(const std::string& what, const std::string& path);

// Calls write(tmp_path) with a temporary path in the same folder that keeps the extension, then
// renames it over path. When write throws or returns false, the temporary file is removed and
// the error propagates (std::runtime_error naming path for a false return).
void write_atomically(const std::string& path,
                      const std::function<bool(const std::string&)>& write);

}  // namespace arapd::geometry::detail
