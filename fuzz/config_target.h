#pragma once
// The TOML config reader as a fuzz target (fuzz/fuzz_config.cpp; replayed by
// tests/learn/common/config_test.cpp): syntax, sections, fields, types, ranges, cross-field
// rules, and the writer's round trip (a config that parses writes back to TOML that parses to
// the same config).
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "geometry/core/error.h"
#include "learn/common/config.h"

namespace arapd::fuzz {

inline int config(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    const learn::Config config = learn::parse_config(text, "fuzz.toml");
    if (learn::parse_config(learn::to_toml(config), "round-trip.toml") != config) __builtin_trap();
  } catch (const geometry::InputError&) {
  }
  return 0;
}

}  // namespace arapd::fuzz
