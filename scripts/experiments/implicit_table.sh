#!/usr/bin/env bash
# The paper's Table 2 on our data (issue 19): ARAPDiffusion and the implicit baselines SALD and
# GenCorres (`arapd-train --variant`, learn/common/variant.h: equal autoencoder epochs; the
# baselines have no latent model) trained from scratch with configs/implicit-demo.toml on the
# point variants of the built-in families, evaluated by arapd-eval, the table written by
# implicit_table.py. HY-LoRA (Hunyuan3D 2.5 + LoRA) needs weights that cannot be obtained here
# and is not run.
#
# Resumable: a finished run or evaluation is kept, a killed run is resumed (nohup ... &).
#
#   OUT=runs/implicit-table scripts/experiments/implicit_table.sh
#   FAMILIES=human VARIANTS="SALD GenCorres" SEEDS="1 2" JOBS=2 scripts/experiments/implicit_table.sh
#   DATA_human=/tmp/human-points: an existing point collection instead of a generated one
#   NO_BUILD=1 ARAPD_BUILD_DIR=/tmp/expbin: programs already built (a copy, while the tree builds)
#   TABLE=docs/path.md: where implicit_table.py writes the table (default: printed only)
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
build="${ARAPD_BUILD_DIR:-$root/build}"
out="${OUT:-$root/runs/implicit-table}"
families="${FAMILIES:-human animal}"
variants="${VARIANTS:-ARAPDiffusion SALD GenCorres}"
seeds="${SEEDS:-1 2}"
samples="${SAMPLES:-100}"
reference="${REFERENCE:-500}"
jobs="${JOBS:-1}"
config="$root/configs/implicit-demo.toml"

if [[ "${NO_BUILD:-0}" != 1 ]]; then
  "$root/scripts/install-deps.sh"
  ARAPD_BUILD_DIR="$build" "$root/scripts/build.sh" arapd-data arapd-train arapd-eval >/dev/null
fi
mkdir -p "$out/data" "$out/runs" "$out/eval" "$out/logs"
# Frozen at the first start, as paper_table.sh's: later source edits cannot change the runs.
[[ -f "$out/config.toml" ]] || cp "$config" "$out/config.toml"
config="$out/config.toml"

# The family's point collection: 220 shapes of 1500 vertices (dataset seed 1, 10% test)
# sampled as clouds of 2048 points with normals (as docs/results.md's implicit runs).
points_data() {
  local family="$1" given="DATA_$1"
  if [[ -n "${!given:-}" ]]; then echo "${!given}"; return; fi
  local meshes="$out/data/$family" points="$out/data/$family-points"
  [[ -f "$meshes/manifest.json" ]] ||
    "$build/apps/arapd-data" make "$family" --count 220 --vertices 1500 --seed 1 --out "$meshes" >/dev/null
  [[ -f "$points/manifest.json" ]] ||
    "$build/apps/arapd-data" points --in "$meshes" --out "$points" --points 2048 --seed 1 >/dev/null
  echo "$points"
}

# train_and_eval FAMILY VARIANT SEED
train_and_eval() {
  local data family="$1" variant="$2" seed="$3"
  data=$(points_data "$family")
  local name="$family-$variant-seed$seed"
  local run="$out/runs/$name" json="$out/eval/$name.json" log="$out/logs/$name.log"
  local start=$SECONDS
  if [[ ! -f "$run/checkpoints/final.pt" ]]; then
    if [[ -f "$run/checkpoints/last.pt" ]]; then
      "$build/apps/arapd-train" --resume --out "$run" --stage all --plain >>"$log" 2>&1
    else
      rm -rf "$run"
      "$build/apps/arapd-train" --config "$config" --data "$data" --out "$run" --stage all \
        --set run.seed="$seed" --variant "$variant" --plain >>"$log" 2>&1
    fi
    echo "$name: trained in $((SECONDS - start)) s" | tee -a "$log"
  fi
  if [[ ! -f "$json" ]]; then
    start=$SECONDS
    "$build/apps/arapd-eval" --run "$run" --samples "$samples" --reference "$reference" \
      --seed "$seed" --threads 1 --json "$json.tmp" >>"$log" 2>&1
    mv "$json.tmp" "$json"
    echo "$name: evaluated in $((SECONDS - start)) s" | tee -a "$log"
  fi
}

for family in $families; do points_data "$family" >/dev/null; done
failed=0
running=0
for family in $families; do
  for seed in $seeds; do
    for variant in $variants; do
      (train_and_eval "$family" "$variant" "$seed" || echo "FAILED: $family $variant $seed (see $out/logs)") &
      running=$((running + 1))
      if ((running >= jobs)); then
        wait -n || failed=1
        running=$((running - 1))
      fi
    done
  done
done
wait || failed=1
/usr/bin/python3 "$root/scripts/experiments/implicit_table.py" "$out/eval" ${TABLE:+--out "$TABLE"}
exit $failed
