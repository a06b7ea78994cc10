#!/usr/bin/env bash
# Issue 16, items 3-6 (protocol changes), measured on the built-in human family with
# configs/small.toml, one training seed, one training at a time on one thread:
#   1. ARAPDiffusion, NoReg (equal budget) and ARAPReg (trained as Huang et al. 2021) with the
#      EMA carried across stages (stages.ema = "carry", the shipped default);
#   2. ARAPDiffusion with stages.ema = "restart";
#   3. the cost of Stage II per epoch: regularizer.directions 6 (random) against all d, and
#      samples_per_step 4 against 16 (a short Stage I, one round, Stage II only).
# Every run is evaluated by arapd-eval with 500 samples against 2000 fresh reference shapes.
# Resumable like paper_table.sh (a finished run or evaluation is kept). Results:
# $OUT/carry.md, $OUT/restart.md (results.py tables) and $OUT/stage2.tsv.
#
#   scripts/experiments/protocol.sh               (OUT defaults to runs/protocol)
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
build="${ARAPD_BUILD_DIR:-$root/build}"
out="${OUT:-$root/runs/protocol}"
mkdir -p "$out"
table="$root/scripts/experiments/paper_table.sh"

FAMILIES=human EFFICIENCY=0 VARIANTS="ARAPDiffusion NoReg ARAPReg" ARAPD_EXPERIMENTS="$out/carry" \
  RESULTS="$out/carry.md" "$table"
FAMILIES=human EFFICIENCY=0 VARIANTS="ARAPDiffusion" SET="stages.ema=restart" \
  ARAPD_EXPERIMENTS="$out/restart" RESULTS="$out/restart.md" "$table"

# Stage II seconds per epoch under each setting (mean of 2 epochs; 198 shapes, 13 steps).
data="$out/carry/data/human"
tsv="$out/stage2.tsv"
[[ -f "$tsv" ]] || printf "directions\tsamples_per_step\tseconds_per_epoch\tl_reg\n" >"$tsv"
for setting in "6 4" "0 4" "6 16" "0 16"; do
  read -r directions samples <<<"$setting"
  grep -q "^$directions	$samples	" "$tsv" && continue
  run="$out/stage2-d$directions-s$samples"
  rm -rf "$run"
  "$build/apps/arapd-train" --config "$root/configs/small.toml" --data "$data" --out "$run" \
    --stage all --plain --set autoencoder.epochs=20 --set diffusion.epochs=40 \
    --set stages.rounds=1 --set stages.autoencoder_epochs=2 --set stages.diffusion_epochs=0 \
    --set stages.eval_samples=0 --set stages.eval_fits=0 \
    --set regularizer.directions="$directions" --set regularizer.samples_per_step="$samples" \
    >"$run.log" 2>&1
  /usr/bin/python3 - "$run/log.jsonl" "$directions" "$samples" >>"$tsv" <<'PY'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
ii = [r for r in rows if r.get("stage") == "II" and "epoch" in r and "event" not in r]
print(f"{sys.argv[2]}\t{sys.argv[3]}\t{sum(r['seconds'] for r in ii) / len(ii):.2f}\t"
      f"{ii[-1]['l_reg']:.4f}")
PY
  rm -rf "$run"
done
cat "$tsv"
