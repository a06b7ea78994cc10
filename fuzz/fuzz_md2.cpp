// libFuzzer harness of arapd::fuzz::md2 (fuzz/geometry_targets.h; scripts/fuzz.sh md2 SECONDS).
#include "fuzz/geometry_targets.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return arapd::fuzz::md2(data, size);
}
