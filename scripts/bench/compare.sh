#!/usr/bin/env bash
# Times arapd-bench and the Python peers (../shared/bench/peers.py) interleaved, in one session,
# because this class of machine drifts by up to 3x between runs. Writes JSON to OUT (default
# out/bench/) and prints the markdown table of docs/benchmarks.md.
#
#   scripts/bench/compare.sh [--quick] [--rounds N] [--out DIR]
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
out="$root/out/bench"
rounds=2
quick=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --quick) quick=(--quick); shift ;;
    --rounds) rounds="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    *) echo "compare.sh: unknown argument '$1'" >&2; exit 2 ;;
  esac
done
peers="$root/../shared/bench/peers.py"
[[ -f "$peers" ]] || { echo "compare.sh: $peers not found (shared/ must sit beside the repo)" >&2; exit 1; }
"$root/scripts/install-deps.sh" --peers
"$root/scripts/build.sh" arapd-bench >/dev/null
mkdir -p "$out"
for r in $(seq 1 "$rounds"); do
  echo "# round $r: arapd-bench"
  OMP_WAIT_POLICY=passive "$root/build/apps/arapd-bench" --gpu-backend cpu "${quick[@]}" \
    --json "$out/arapd-$r.json" >"$out/arapd-$r.txt"
  echo "# round $r: peers.py"
  /usr/bin/python3 "$peers" "${quick[@]}" --json "$out/peers-$r.json" >"$out/peers-$r.txt" 2>&1
done
/usr/bin/python3 "$root/scripts/bench/table.py" "$out" "$rounds"
