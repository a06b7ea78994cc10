#!/usr/bin/env bash
# Configures and builds arapd in build/ (Release, ccache when installed).
#   scripts/build.sh              build everything (libraries, programs, tests)
#   scripts/build.sh T1 T2 ...    build only these targets (e.g. arapd-demo)
# The configure step always enables tests and programs, so one build folder serves every script.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build="${ARAPD_BUILD_DIR:-$root/build}"
jobs="${ARAPD_JOBS:-$(nproc)}"
# ccache keys on the compiler command line; relative paths let clones elsewhere share the cache.
export CCACHE_BASEDIR="${CCACHE_BASEDIR:-$root}"
export CCACHE_NOHASHDIR="${CCACHE_NOHASHDIR:-1}"
# learn/ compiles with a precompiled LibTorch header; ccache caches such compiles only with these.
export CCACHE_SLOPPINESS="${CCACHE_SLOPPINESS:-pch_defines,time_macros,include_file_mtime,include_file_ctime}"
# ARAPD_BUILD_TYPE, ARAPD_CXX_FLAGS, ARAPD_LINK_FLAGS, ARAPD_BUILD_APPS, ARAPD_WITH_CUDA
# (AUTO, ON, OFF): scripts/test.sh --sanitize sets them.
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE="${ARAPD_BUILD_TYPE:-Release}" \
  -DCMAKE_CXX_FLAGS="${ARAPD_CXX_FLAGS:-}" -DCMAKE_EXE_LINKER_FLAGS="${ARAPD_LINK_FLAGS:-}" \
  -DCMAKE_SHARED_LINKER_FLAGS="${ARAPD_LINK_FLAGS:-}" -DARAPD_BUILD_TESTS=ON \
  -DARAPD_BUILD_APPS="${ARAPD_BUILD_APPS:-ON}" -DARAPD_WITH_CUDA="${ARAPD_WITH_CUDA:-AUTO}" \
  >/dev/null
if [[ $# -gt 0 ]]; then
  cmake --build "$build" -j "$jobs" --target "$@"
else
  cmake --build "$build" -j "$jobs"
fi
