#!/usr/bin/env bash
# Issue 15 part 2: Stage I of configs/quality.toml on a built-in collection of ~2000 shapes, then
# e_r (and the largest vertex error) on its test shapes. Resumable: a second call continues the
# training from its last checkpoint and skips what is done.
#   scripts/experiments/quality.sh [FAMILY [COUNT]]    (default: human 2200)
#   OUT=folder (default out/experiments/quality) THREADS=1 (run.threads) SET="k=v ..." (--set)
#   CONFIG=configs/demo.toml STAGE=all: the demo's whole run instead (e_r then of the Stage I
#   checkpoint and of the final one)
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
stage=${STAGE:-I}
done_file=$run/checkpoints/$([[ $stage == all ]] && echo final || echo stage1).pt
if [[ -f $done_file ]]; then
  echo "stage $stage done: $run"
elif [[ -f $run/checkpoints/last.pt ]]; then
  "$bin/arapd-train" --resume --stage "$stage" --out "$run" --plain
else
  start=$(date +%s)
  "$bin/arapd-train" --config "${CONFIG:-$root/configs/quality.toml}" --data "$data" \
    --out "$run" --stage "$stage" "${sets[@]}" --plain
  echo "stage $stage wall time: $(($(date +%s) - start)) s" | tee "$out/$family$count-time.txt"
fi
# e_r (and e_r opt) on the test shapes; few samples: the generative metrics are not the point.
for checkpoint in stage1 $([[ $stage == all ]] && echo final); do
  "$bin/arapd-eval" --run "$run" --checkpoint "$checkpoint" --samples 100 --et-samples 0 \
    --opt-iterations 0 --json "$out/$family$count-eval-$checkpoint.json"
done
