#!/usr/bin/env bash
# Installs what is missing, builds, and runs every test. Exits non-zero on any failure.
#   scripts/test.sh              the Release build in build/ and every test (what CI runs)
#   scripts/test.sh --sanitize   an ASan + UBSan build in build-asan/, then the geometry, gpu
#                                (cpu and lavapipe) and learn tests under both sanitizers
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/scripts/install-deps.sh"
if [[ ${1:-} == --sanitize ]]; then
  export ARAPD_BUILD_DIR="${ARAPD_BUILD_DIR:-$root/build-asan}"
  # Release's optimizer with -g: the code the programs run, with readable reports.
  export ARAPD_BUILD_TYPE=RelWithDebInfo
  export ARAPD_CXX_FLAGS="-fsanitize=address,undefined -fno-omit-frame-pointer \
-fno-sanitize-recover=undefined"
  export ARAPD_LINK_FLAGS="-fsanitize=address,undefined"
  export ARAPD_BUILD_APPS=OFF  # the libraries' tests only; the programs' tests are the fault suite's
  export ARAPD_WITH_CUDA=OFF   # no device here, and nvcc's host pass would need the flags too
  "$root/scripts/build.sh"
  export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:strict_string_checks=1"
  export LSAN_OPTIONS="suppressions=$root/scripts/sanitize.supp:print_suppressions=0"
  export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
  # The CUDA kernels compiled for the CPU build themselves without the sanitizers: not here.
  ctest --test-dir "$ARAPD_BUILD_DIR" --output-on-failure --no-tests=error \
    -j "${ARAPD_JOBS:-$(nproc)}" -R '^(geometry|gpu|learn)\.' -E 'cuda_emulation'
  exit
fi
"$root/scripts/build.sh"
build="${ARAPD_BUILD_DIR:-$root/build}"
ctest --test-dir "$build" --output-on-failure --no-tests=error -j "${ARAPD_JOBS:-$(nproc)}"
