// libFuzzer harness of arapd::fuzz::npy (fuzz/geometry_targets.h; scripts/fuzz.sh npy SECONDS).
#include "fuzz/geometry_targets.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return arapd::fuzz::npy(data, size);
}
