#!/usr/bin/env bash
# Issue 20: conditional generation measured on the Table 1 runs of docs/results.md
# (configs/small.toml, ~200 shapes per family: runs/protocol/carry, made by protocol.sh and
# paper_table.sh). Per family and training seed, three conditional models, each on a copy of its
# run (config.toml, run.json, checkpoints/final.pt):
#   ARAPDiff   arapd-train --stage conditional on the ARAPDiffusion run (the weighted p_sync^c term)
#   NoLaReg-c  the same with conditional.latent_weighting = false (same epochs, p_data only)
#   ARAPReg    the same conditional diffusion on the ARAPReg baseline's VAE decoder (the paper's
#              baseline construction)
# with [conditional] as configs/small.toml has it (8 tokens of width 64, 200 epochs, 2 rounds of 20), then
# arapd-eval --conditional (n = 8 completions of 2 held-out views of each of the 22 test shapes).
# Resumable: a finished model or evaluation is kept, a killed training resumed. Results:
# $OUT/conditional.md (mean +- std over seeds) and $OUT/eval/*.json.
#
#   scripts/experiments/conditional.sh        (SRC=runs/protocol/carry, OUT=runs/conditional,
#                                              FAMILIES="human animal", SEEDS="1 2")
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
build="${ARAPD_BUILD_DIR:-$root/build}"
src="${SRC:-$root/runs/protocol/carry}"
out="${OUT:-$root/runs/conditional}"
families="${FAMILIES:-human animal}"
seeds="${SEEDS:-1 2}"
mkdir -p "$out/runs" "$out/eval" "$out/logs"
small=(--set conditional.width=64 --set conditional.epochs=200 --set conditional.tokens=8 --set conditional.views=8
       --set conditional.view_points=512 --set conditional.rounds=2 --set conditional.round_epochs=20)

for family in $families; do
  for seed in $seeds; do
    for variant in ARAPDiff NoLaReg-c ARAPReg; do
      base=ARAPDiffusion
      extra=()
      [[ "$variant" == ARAPReg ]] && base=ARAPReg
      [[ "$variant" == NoLaReg-c ]] && extra=(--set conditional.latent_weighting=false)
      name="$family-$variant-seed$seed"
      run="$out/runs/$name"
      from="$src/runs/$family-$base-seed$seed"
      if [[ ! -f "$run/conditional/final.pt" ]]; then
        if [[ -f "$run/conditional/last.pt" ]]; then
          "$build/apps/arapd-train" --stage conditional --run "$run" --resume --plain \
            >>"$out/logs/$name.log" 2>&1
        else
          rm -rf "$run"
          mkdir -p "$run/checkpoints"
          cp "$from/config.toml" "$from/run.json" "$run/"
          cp "$from/checkpoints/final.pt" "$run/checkpoints/"
          "$build/apps/arapd-train" --stage conditional --run "$run" "${small[@]}" "${extra[@]}" \
            --plain >"$out/logs/$name.log" 2>&1
        fi
      fi
      json="$out/eval/$name.json"
      if [[ ! -f "$json" ]]; then
        "$build/apps/arapd-eval" --run "$run" --conditional --n 8 --views 2 --seed 1 \
          --json "$json" >>"$out/logs/$name.log" 2>&1
      fi
      echo "$name done"
    done
  done
done

/usr/bin/python3 - "$out" >"$out/conditional.md" <<'PY'
import json, statistics, sys, pathlib
out = pathlib.Path(sys.argv[1])
rows = {}
for f in sorted((out / "eval").glob("*.json")):
    family, variant, seed = f.stem.split("-seed")[0].split("-", 1) + [f.stem.split("-seed")[1]]
    run = json.load(open(f))["runs"][0]
    log = [json.loads(l) for l in open(out / "runs" / f.stem / "conditional" / "log.jsonl")]
    seconds = sum(l.get("seconds", 0) for l in log if l.get("stage") == "conditional")
    draws = [l for l in log if l.get("event") == "p_sync^c"]
    mean_w = draws[-1]["mean_w"] if draws else float("nan")
    rows.setdefault((family, variant), []).append(
        [1000 * run["mean_of_n"], 1000 * run["best_of_n"], 1000 * run["diversity"],
         1000 * run["scan_to_completion"], 1000 * run["unconditional_mean_of_n"],
         1000 * run["unconditional_best_of_n"], 1000 * run["reconstruction"], mean_w, seconds])
def cell(values, digits=1):
    values = [v for v in values if v == v]
    if not values: return "n/a"
    m = statistics.mean(values)
    s = statistics.stdev(values) if len(values) > 1 else 0.0
    return f"{m:.{digits}f} ± {s:.{digits}f}"
print("| family | conditional model | seeds | error mean-of-8 (mm) | best-of-8 (mm) | diversity (mm) | "
      "scan-to-completion (mm) | unconditional mean-of-8 (mm) | unconditional best-of-8 (mm) | "
      "reconstruction (mm) | mean w of last p_sync^c | training s |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|")
for (family, variant), r in sorted(rows.items()):
    cols = list(zip(*r))
    print(f"| {family} | {variant} | {len(r)} | " + " | ".join(cell(c) for c in cols[:7]) +
          f" | {cell(cols[7], 3)} | {cell(cols[8], 0)} |")
PY
cat "$out/conditional.md"
