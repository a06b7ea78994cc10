#!/usr/bin/env bash
# Issue 15 part 2: Stage I of configs/quality.toml on a built-in collection ~10x the demo's, then
# e_r (and the largest vertex error) on its test shapes. Resumable: a second call continues the
# training from its last checkpoint and skips what is done.
#   scripts/experiments/quality.sh [FAMILY [COUNT]]    (default: human 2200)
#   OUT=folder (default out/experiments/quality) THREADS=1 (run.threads) SET="k=v ..." (--set)
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
family=${1:-human}
count=${2:-2200}
out=${OUT:-$root/out/experiments/quality}
bin=$root/build/apps
data=$out/$family$count
run=$out/$family$count-run
mkdir -p "$out"
[[ -f $data/manifest.json ]] ||
  "$bin/arapd-data" make "$family" --count "$count" --vertices 1500 --seed 1 --out "$data"
sets=(--set "run.threads=${THREADS:-1}")
for s in ${SET:-}; do sets+=(--set "$s"); done
if [[ -f $run/checkpoints/stage1.pt ]]; then
  echo "stage I done: $run"
elif [[ -f $run/checkpoints/last.pt ]]; then
  "$bin/arapd-train" --resume --out "$run" --plain
else
  start=$(date +%s)
  "$bin/arapd-train" --config "$root/configs/quality.toml" --data "$data" --out "$run" \
    "${sets[@]}" --plain
  echo "stage I wall time: $(($(date +%s) - start)) s" | tee "$out/$family$count-time.txt"
fi
# e_r (and e_r opt) on the test shapes; few samples: the generative metrics are not the point.
"$bin/arapd-eval" --run "$run" --samples 100 --et-samples 0 --opt-iterations 0 \
  --json "$out/$family$count-eval.json"
