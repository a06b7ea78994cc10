#!/usr/bin/env bash
# Configures and builds arapd in build/ (Release, ccache when installed). Extra arguments go to
# the CMake configure step, e.g. scripts/build.sh -DARAPD_BUILD_TESTS=OFF.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build="${ARAPD_BUILD_DIR:-$root/build}"
jobs="${ARAPD_JOBS:-$(nproc)}"
# ccache keys on the compiler command line; relative paths let clones elsewhere share the cache.
export CCACHE_BASEDIR="${CCACHE_BASEDIR:-$root}"
export CCACHE_NOHASHDIR="${CCACHE_NOHASHDIR:-1}"
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Release "$@" >/dev/null
cmake --build "$build" -j "$jobs"
