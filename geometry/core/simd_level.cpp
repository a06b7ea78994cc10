#include "geometry/core/simd_level.h"

#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <string>

#include "geometry/core/error.h"

namespace arapd::geometry {
namespace {

// The cap ARAPD_ISA asks for; the hardware level when unset or empty.
SimdLevel requested_cap() {
  const char* text = std::getenv("ARAPD_ISA");
  if (text == nullptr || *text == '\0') return SimdLevel::kAvx512;
  const std::string value = text;
  if (value == "generic") return SimdLevel::kDefault;
  if (value == "avx2") return SimdLevel::kAvx2;
  if (value == "avx512") return SimdLevel::kAvx512;
  throw InputError("ARAPD_ISA='" + value + "': expected generic, avx2 or avx512 (or unset)");
}

}  // namespace

SimdLevel hardware_simd_level() {
  static const SimdLevel level = [] {
    __builtin_cpu_init();
    // POPCNT, BMI1 and BMI2 came with AVX2 on every x86 CPU (Haswell, Excavator, Zen); the bit
    // kernels (marching_cubes) use them on both levels.
    const bool bits = __builtin_cpu_supports("popcnt") && __builtin_cpu_supports("bmi") &&
                      __builtin_cpu_supports("bmi2");
    if (bits && __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq") &&
        __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512bw") &&
        __builtin_cpu_supports("fma"))
      return SimdLevel::kAvx512;
    if (bits && __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma"))
      return SimdLevel::kAvx2;
    return SimdLevel::kDefault;
  }();
  return level;
}

SimdLevel best_simd_level() {
  static const SimdLevel level = std::min(hardware_simd_level(), requested_cap());
  return level;
}

const char* simd_level_name(SimdLevel level) {
  switch (level) {
    case SimdLevel::kAvx512:
      return "avx512";
    case SimdLevel::kAvx2:
      return "avx2";
    case SimdLevel::kDefault:
      return "generic";
  }
  return "?";
}

std::string cpu_and_simd_description() {
  std::string model = "unknown CPU";
  std::ifstream info("/proc/cpuinfo");
  for (std::string line; std::getline(info, line);) {
    if (line.rfind("model name", 0) != 0) continue;
    const std::size_t colon = line.find(':');
    if (colon != std::string::npos) model = line.substr(line.find_first_not_of(" \t", colon + 1));
    break;
  }
  const char* cap = std::getenv("ARAPD_ISA");
  return model + "; ISA path " + simd_level_name(best_simd_level()) + " (CPU " +
         simd_level_name(hardware_simd_level()) +
         (cap && *cap ? std::string(", ARAPD_ISA=") + cap : std::string(", ARAPD_ISA unset")) + ")";
}

}  // namespace arapd::geometry
