#pragma once
// Option checks for numbers whose messages name the rule: CLI11's PositiveNumber and
// NonNegativeNumber print their upper bound, the largest double, as 309 digits ("Value 0 not
// in range 0.000000 to 1797693..."). Ours say "--n: expected a number > 0, got 0".
#include <cmath>
#include <cstdlib>
#include <string>

#include <CLI/CLI.hpp>

namespace arapd::apps {

namespace detail {

inline CLI::Validator number_check(bool allow_zero) {
  const std::string rule = allow_zero ? "a number >= 0" : "a number > 0";
  return CLI::Validator(
      [allow_zero, rule](std::string& input) -> std::string {
        char* end = nullptr;
        const double value = std::strtod(input.c_str(), &end);
        const bool number = !input.empty() && end != nullptr && *end == '\0';
        if (number && std::isfinite(value) && (value > 0.0 || (allow_zero && value == 0.0)))
          return {};
        return "expected " + rule + ", got '" + input + "'";
      },
      allow_zero ? "NONNEGATIVE" : "POSITIVE");
}

}  // namespace detail

inline const CLI::Validator kPositive = detail::number_check(false);
inline const CLI::Validator kNonNegative = detail::number_check(true);

}  // namespace arapd::apps
