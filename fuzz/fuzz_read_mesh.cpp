// libFuzzer harness of arapd::fuzz::read_mesh (fuzz/geometry_targets.h; scripts/fuzz.sh read_mesh
// SECONDS).
#include "fuzz/geometry_targets.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return arapd::fuzz::read_mesh(data, size);
}
