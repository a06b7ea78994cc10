#pragma once
// Errors raised on bad input. Messages name the file, field or shape and what was expected.

#include <stdexcept>
#include <string>

namespace arapd::geometry {

// Bad input data: a malformed file, a wrong shape, NaN coordinates, an index out of range.
class InputError : public std::runtime_error {
 public:
  explicit InputError(const std::string& what) : std::runtime_error(what) {}
};

}  // namespace arapd::geometry
