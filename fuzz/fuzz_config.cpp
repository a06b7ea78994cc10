// libFuzzer harness of arapd::fuzz::config (fuzz/config_target.h; scripts/fuzz.sh config SECONDS).
#include "fuzz/config_target.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return arapd::fuzz::config(data, size);
}
