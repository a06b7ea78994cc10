#!/usr/bin/env bash
# Builds and runs one libFuzzer target of fuzz/ (issue 22):
#   scripts/fuzz.sh TARGET SECONDS     e.g. scripts/fuzz.sh read_mesh 600
#   scripts/fuzz.sh --list             the targets
# Targets: read_mesh (PLY/OBJ/OFF), read_point_set (PLY/XYZ), npy, bvh, md2 (assimp import),
# config (the TOML reader and its writer's round trip), collection_json (manifest.json and
# split.json of a dataset folder). Built with clang, -fsanitize=fuzzer,address,undefined, in
# build-fuzz/ (ARAPD_FUZZ_BUILD_DIR). The corpus grows in build-fuzz/corpus/TARGET, seeded from
# tests/data and from the regression inputs in tests/data/fuzz/TARGET; a finding is written to
# build-fuzz/findings/TARGET and the script exits non-zero. Keep every finding, once fixed, in
# tests/data/fuzz/TARGET/: the geometry.FuzzRegressions tests replay them in every test run.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build="${ARAPD_FUZZ_BUILD_DIR:-$root/build-fuzz}"
targets=(read_mesh read_point_set npy bvh md2 config collection_json)
if [[ ${1:-} == --list ]]; then
  printf '%s\n' "${targets[@]}"
  exit 0
fi
if [[ $# -ne 2 ]]; then
  echo "usage: scripts/fuzz.sh TARGET SECONDS (scripts/fuzz.sh --list)" >&2
  exit 2
fi
target=$1 seconds=$2
[[ " ${targets[*]} " == *" $target "* ]] || {
  echo "scripts/fuzz.sh: unknown target '$target' (--list)" >&2
  exit 2
}
# ARAPD_FUZZ_SKIP_BUILD=1: the targets are built (cmake --build build-fuzz), run only; for
# fuzzers run in parallel, which must not build in one folder at once.
if [[ ${ARAPD_FUZZ_SKIP_BUILD:-0} != 1 ]]; then
"$root/scripts/install-deps.sh"
command -v clang++ >/dev/null || { echo "scripts/fuzz.sh: clang++ missing" >&2; exit 1; }
flags="-g -O1 -fno-omit-frame-pointer -fsanitize=fuzzer-no-link,address,undefined"
flags+=" -fno-sanitize-recover=undefined"
cmake -S "$root" -B "$build" -DARAPD_FUZZ=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_CXX_FLAGS="$flags" \
  -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" -DARAPD_BUILD_TESTS=OFF \
  -DARAPD_BUILD_APPS=OFF >/dev/null
cmake --build "$build" -j "${ARAPD_JOBS:-$(nproc)}" --target "fuzz_$target"
fi

# Seeds: the test inputs of the target's format, and the kept findings.
corpus="$build/corpus/$target" seeds="$build/seeds/$target" findings="$build/findings/$target"
mkdir -p "$corpus" "$seeds" "$findings"
data="$root/tests/data"
seed() { # seed PREFIX_BYTE FILE...: a seed per file, behind the byte that picks the format
  local prefix=$1
  shift
  for f in "$@"; do
    [[ -f $f ]] || continue
    if [[ -n $prefix ]]; then
      { printf "\\x$prefix"; cat "$f"; } >"$seeds/$(basename "$f").seed"
    else
      cp "$f" "$seeds/$(basename "$f").seed"
    fi
  done
}
case $target in
  read_mesh)
    seed 00 $(find "$data" -name '*.ply')
    seed 01 $(find "$data" -name '*.obj')
    seed 02 $(find "$data" -name '*.off')
    ;;
  read_point_set)
    seed 00 $(find "$data" -name '*.ply')
    seed 01 $(find "$data" -name '*.xyz')
    ;;
  npy) seed "" $(find "$data" -name '*.npy') ;;
  bvh) seed "" $(find "$data" -name '*.bvh') ;;
  md2) seed "" /usr/share/assimp/models/MD2/*.md2 ;;
  config) seed "" "$root"/configs/*.toml $(find "$data" -name '*.toml') ;;
  collection_json) seed 00 $(find "$data" -name 'manifest.json') ;;
esac
[[ -d $data/fuzz/$target ]] && cp "$data/fuzz/$target"/* "$seeds/" 2>/dev/null || true

cd "$findings"
set +e
ASAN_OPTIONS=detect_leaks=1 LSAN_OPTIONS="suppressions=$root/fuzz/lsan.supp" \
  "$build/fuzz/fuzz_$target" -max_total_time="$seconds" -timeout=10 \
  -rss_limit_mb=2048 -max_len=65536 -print_final_stats=1 "$corpus" "$seeds" 2>&1 |
  tee "$build/fuzz-$target.log" | grep -E "^#[0-9]+ +(INITED|DONE|NEW)|ERROR|SUMMARY|stat::|Done" |
  tail -n 30
status=${PIPESTATUS[0]}
set -e
echo "scripts/fuzz.sh: $target: corpus $(ls "$corpus" | wc -l) inputs; log $build/fuzz-$target.log"
if [[ $status -ne 0 ]]; then
  echo "scripts/fuzz.sh: $target: a finding (exit $status) in $findings:" >&2
  ls "$findings" >&2
fi
exit $status
