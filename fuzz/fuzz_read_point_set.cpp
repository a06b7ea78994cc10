// libFuzzer harness of arapd::fuzz::read_point_set (fuzz/geometry_targets.h; scripts/fuzz.sh
// read_point_set SECONDS).
#include "fuzz/geometry_targets.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return arapd::fuzz::read_point_set(data, size);
}
