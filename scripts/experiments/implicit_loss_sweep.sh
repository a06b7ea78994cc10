#!/usr/bin/env bash
# The implicit data term's weights on a short budget (issue 18; docs/training.md "Implicit loss
# weights"): Stage I of configs/implicit-demo.toml at 40 epochs (lr decay 0.97) for each
# setting of implicit.surface_weight / eikonal_weight / normal_weight / distance_weight below,
# each evaluated with 20 samples (e_r and the topology of the 22 test reconstructions are what
# the sweep compares), then one row per setting.
#
# Resumable: a finished run or evaluation is kept, a killed run is resumed.
#
#   DATA=/tmp/human-points OUT=/tmp/loss-sweep scripts/experiments/implicit_loss_sweep.sh
#   SETTINGS="w10" JOBS=2: a subset; NO_BUILD=1 ARAPD_BUILD_DIR=/tmp/expbin as implicit_table.sh
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
build="${ARAPD_BUILD_DIR:-$root/build}"
out="${OUT:-$root/runs/implicit-loss-sweep}"
data="${DATA:?DATA=<a points collection (arapd-data points)>}"
jobs="${JOBS:-1}"
config="$root/configs/implicit-demo.toml"

# name: [surface, eikonal, normal, distance] weights. min_component_fraction = 0 throughout:
# the sweep counts the function's own topology.
declare -A weights=(
  [w1]="1 0.1 1 0"        # the plain sum (IGR's weights on a squared surface term)
  [w10]="10 0.1 1 0"      # configs/implicit-demo.toml's
  [w100]="100 0.1 1 0"
  [w100-e1]="100 1 1 0"
  [w100-e10]="100 10 1 0"
  [w10-d10]="10 0.1 1 10" # with the near samples' tangent-plane distance
)
settings="${SETTINGS:-w1 w10 w100 w100-e1 w100-e10 w10-d10}"

if [[ "${NO_BUILD:-0}" != 1 ]]; then
  "$root/scripts/install-deps.sh"
  ARAPD_BUILD_DIR="$build" "$root/scripts/build.sh" arapd-train arapd-eval >/dev/null
fi
mkdir -p "$out"

run_setting() {
  local name="$1" run="$out/$1" log="$out/$1.log"
  read -r s e n d <<<"${weights[$name]}"
  if ! grep -qs '"event":"done"' "$run/log.jsonl"; then
    if [[ -f "$run/checkpoints/last.pt" ]]; then
      "$build/apps/arapd-train" --resume --out "$run" --stage I --plain >>"$log" 2>&1
    else
      rm -rf "$run"
      "$build/apps/arapd-train" --config "$config" --data "$data" --out "$run" --stage I --plain \
        --set autoencoder.epochs=40 --set autoencoder.lr_decay=0.97 \
        --set implicit.surface_weight="$s" --set implicit.eikonal_weight="$e" \
        --set implicit.normal_weight="$n" --set implicit.distance_weight="$d" \
        --set implicit.min_component_fraction=0 >>"$log" 2>&1
    fi
  fi
  if [[ ! -f "$out/$name.json" ]]; then
    "$build/apps/arapd-eval" --run "$run" --samples 20 --reference 50 --et-samples 10 \
      --threads 1 --json "$out/$name.json.tmp" >>"$log" 2>&1
    mv "$out/$name.json.tmp" "$out/$name.json"
  fi
}

running=0
failed=0
for name in $settings; do
  [[ -n "${weights[$name]:-}" ]] || { echo "unknown setting '$name'" >&2; exit 2; }
  run_setting "$name" &
  running=$((running + 1))
  if ((running >= jobs)); then
    wait -n || failed=1
    running=$((running - 1))
  fi
done
while ((running > 0)); do
  wait -n || failed=1
  running=$((running - 1))
done
((failed == 0)) || { echo "a setting failed: see $out/*.log" >&2; exit 1; }

printf '| setting | surface, eikonal, normal, distance | e_r (mm) | genus-0 test | genus-0 samples |\n|---|---|---|---|---|\n'
for name in $settings; do
  python3 - "$out/$name.json" "$name" "${weights[$name]}" <<'PY'
import json, sys
run = json.load(open(sys.argv[1]))["runs"][0]
imp, e_r = run["implicit"], run["metrics"]["e_r"]["value"]
print(f"| {sys.argv[2]} | {sys.argv[3]} | {e_r:.1f} | {imp['genus0_test_reconstructions']}/{run['counts']['test']} "
      f"| {imp['genus0_surfaces']}/{run['samples']} |")
PY
done
