#pragma once
// Errors raised on bad input and failed output. Messages name the file, field or shape and what
// was expected (or, for output, the system's reason).

#include <stdexcept>
#include <string>

namespace arapd::geometry {

// Bad input data: a malformed file, a wrong shape, NaN coordinates, an index out of range.
class InputError : public std::runtime_error {
 public:
  explicit InputError(const std::string& what) : std::runtime_error(what) {}
};

// An output that could not be written whole: a full disk, a read-only folder, no permission.
// The message names the file and the system's reason ("No space left on device"). Programs exit
// 1 on it (DESIGN.md section 6) and leave no partial file behind.
class OutputError : public std::runtime_error {
 public:
  explicit OutputError(const std::string& what) : std::runtime_error(what) {}
};

}  // namespace arapd::geometry
