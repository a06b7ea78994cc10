// libFuzzer harness of arapd::fuzz::bvh (fuzz/geometry_targets.h; scripts/fuzz.sh bvh SECONDS).
#include "fuzz/geometry_targets.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return arapd::fuzz::bvh(data, size);
}
