#!/usr/bin/env bash
# The paper's Table 1 on our data (issue #5): trains and evaluates ARAPDiffusion, the four
# ablations (NoReg, NoDeReg, NoLaReg, AlterDiff) and the ARAPReg baseline on the built-in
# `human` and `animal` families with configs/small.toml (the ~200-shape recipe, named demo.toml
# until issue 15), then the data-efficiency runs (50% / 100% / 200% of the training shapes,
# NoReg vs ARAPDiffusion), and writes docs/results.md.
#
# Resumable: a finished run or evaluation is kept, a killed run is resumed, so the script can be
# stopped at any time and started again (e.g. in the background: nohup ... &). Everything goes
# under $ARAPD_EXPERIMENTS (default runs/experiments).
#
#   scripts/experiments/paper_table.sh              everything
#   FAMILIES=human VARIANTS="ARAPDiffusion NoReg" scripts/experiments/paper_table.sh
#   SEEDS="1 2" SAMPLES=500 JOBS=2 scripts/experiments/paper_table.sh
#   EFFICIENCY=0 scripts/experiments/paper_table.sh  skip the data-efficiency runs
#   RESULTS=path.md  where the table goes (default docs/results.md)
#   PC_SWEEP=50,...,95  r_deform percentiles of the correlation sweep (Fig. 4b; arapd-eval)
#   REFERENCE=2000  fresh shapes of the family generator for d_W (arapd-eval --reference)
#
# Each variant is `arapd-train --variant NAME` (learn/common/variant.h): the method's config
# with the ablation's change and equal epochs (NoReg and ARAPReg train Stage I for the epochs
# the rounds would use).
# JOBS runs that many trainings at once (each uses run.threads = 1 of small.toml).
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
build="${ARAPD_BUILD_DIR:-$root/build}"
out="${ARAPD_EXPERIMENTS:-$root/runs/experiments}"
families="${FAMILIES:-human animal}"
variants="${VARIANTS:-ARAPDiffusion NoReg NoDeReg NoLaReg AlterDiff ARAPReg}"
seeds="${SEEDS:-1}"
samples="${SAMPLES:-500}"
et_samples="${ET_SAMPLES:-100}"
jobs="${JOBS:-1}"
efficiency="${EFFICIENCY:-1}"
config="${CONFIG:-$root/configs/small.toml}"
reference="${REFERENCE:-2000}"
pc_sweep="${PC_SWEEP:-50,60,70,80,90,95}"
# SET="a.b=1 c.d=2": --set overrides for every run (e.g. stages.ema=restart); each run's
# config.toml records them.
SET_ARGS=""
for assignment in ${SET:-}; do SET_ARGS+=" --set $assignment"; done

# NO_BUILD=1: use the programs already in $ARAPD_BUILD_DIR (e.g. a copy, while the source
# tree builds something else).
if [[ "${NO_BUILD:-0}" != 1 ]]; then
  "$root/scripts/install-deps.sh"
  ARAPD_BUILD_DIR="$build" "$root/scripts/build.sh" arapd-data arapd-train arapd-eval >/dev/null
fi
mkdir -p "$out/data" "$out/runs" "$out/eval" "$out/logs"
# The config is frozen into $out at the first start, so editing the source tree (a new config
# field, a changed default) cannot break or change the runs still to come; a later start with
# a different CONFIG is refused.
if [[ ! -f "$out/config.toml" ]]; then
  cp "$config" "$out/config.toml"
elif ! cmp -s "$config" "$out/config.toml" && [[ "${CONFIG_CHANGED_OK:-0}" != 1 ]]; then
  echo "paper_table.sh: $config differs from the config these runs started with" \
    "($out/config.toml); use a new ARAPD_EXPERIMENTS folder (or CONFIG_CHANGED_OK=1)" >&2
  exit 2
fi
config="$out/config.toml"

# make_data NAME FAMILY COUNT: the dataset folder (seed 1, 1500 vertices, 10% test).
make_data() {
  local dir="$out/data/$1"
  if [[ ! -f "$dir/manifest.json" ]]; then
    "$build/apps/arapd-data" make "$2" --count "$3" --vertices 1500 --seed 1 --out "$dir" >/dev/null
  fi
  echo "$dir"
}

# train_and_eval DATA_NAME VARIANT SEED: one run and its evaluation; skips what is done.
train_and_eval() {
  local data="$out/data/$1" variant="$2" seed="$3"
  local name="$1-$variant-seed$seed"
  local run="$out/runs/$name" json="$out/eval/$name.json" log="$out/logs/$name.log"
  local start=$SECONDS
  if [[ ! -f "$run/checkpoints/final.pt" ]]; then
    if [[ -f "$run/checkpoints/last.pt" ]]; then
      "$build/apps/arapd-train" --resume --out "$run" --plain >>"$log" 2>&1
    else
      rm -rf "$run"
      # shellcheck disable=SC2046
      "$build/apps/arapd-train" --config "$config" --data "$data" --out "$run" --stage all \
        --set run.seed="$seed" --variant "$variant" $SET_ARGS --plain >>"$log" 2>&1
    fi
    echo "$name: trained in $((SECONDS - start)) s" | tee -a "$log"
  fi
  if [[ ! -f "$json" || "$json" -ot "$run/checkpoints/final.pt" ]]; then
    start=$SECONDS
    "$build/apps/arapd-eval" --run "$run" --samples "$samples" --et-samples "$et_samples" \
      --reference "$reference" --pc-sweep "$pc_sweep" --seed "$seed" --json "$json" \
      >>"$log" 2>&1
    echo "$name: evaluated in $((SECONDS - start)) s" | tee -a "$log"
  fi
}

tasks=()
for family in $families; do
  make_data "$family" "$family" 220 >/dev/null
  for seed in $seeds; do
    for variant in $variants; do tasks+=("$family $variant $seed"); done
  done
done
if [[ "$efficiency" == 1 ]]; then
  make_data human-50 human 110 >/dev/null
  make_data human-200 human 440 >/dev/null
  for seed in $seeds; do
    for variant in ARAPDiffusion NoReg; do
      tasks+=("human-50 $variant $seed" "human-200 $variant $seed")
    done
  done
fi

# Runs the tasks, JOBS at a time; a failed task is reported and the others go on.
failed=0
running=0
for task in "${tasks[@]}"; do
  # shellcheck disable=SC2086
  (train_and_eval $task || echo "FAILED: $task (see $out/logs)") &
  running=$((running + 1))
  if ((running >= jobs)); then
    wait -n || failed=1
    running=$((running - 1))
  fi
done
wait || failed=1

results="${RESULTS:-$root/docs/results.md}"
/usr/bin/python3 "$root/scripts/experiments/results.py" "$out" "$results" \
  "${CONFIG:-configs/small.toml}${SET:+ with $SET}"
echo "results: $results (runs and evaluations under $out)"
exit "$failed"
