// libFuzzer harness of arapd::fuzz::collection_json (fuzz/geometry_targets.h; scripts/fuzz.sh
// collection_json SECONDS).
#include "fuzz/geometry_targets.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return arapd::fuzz::collection_json(data, size);
}
