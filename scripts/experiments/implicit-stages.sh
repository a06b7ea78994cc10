#!/usr/bin/env bash
# Issue 19: the implicit Stages II and III on the trained Stage I runs of issue 18
# (scripts/experiments/implicit-runs/README.md), then arapd-eval as for Stage I. Resumable:
# a family whose final.pt exists is not trained again, one whose JSON exists not evaluated.
#
# A Stage I run of the old implicit-demo.toml (the same Stage I fields as today's) is copied and
# its [stages], [regularizer] and [scoring] sections, and the [implicit] fields it lacks, are
# taken from today's configs/implicit-demo.toml: the same run as training today's config from
# scratch (Stage I is deterministic in the seed), without repeating its 45 minutes.
#
#   FAMILIES="human animal" STAGE_ONE_human=/tmp/imp-long STAGE_ONE_animal=/tmp/imp-animal \
#     OUT=runs/implicit scripts/experiments/implicit-stages.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=${ARAPD_BUILD_DIR:-build}/apps
OUT=${OUT:-runs/implicit}
FAMILIES=${FAMILIES:-human animal}
SAMPLES=${SAMPLES:-100}
REFERENCE=${REFERENCE:-500}
mkdir -p "$OUT"
for family in $FAMILIES; do
  source_var="STAGE_ONE_${family}"
  source=${!source_var:?set $source_var to a finished Stage I run of the family}
  run="$OUT/$family-all"
  if [[ ! -d $run ]]; then
    cp -r "$source" "$run.tmp"
    /usr/bin/python3 - "$run.tmp/config.toml" configs/implicit-demo.toml <<'PY'
import re, sys
run_path, shipped_path = sys.argv[1], sys.argv[2]
def sections(text):
    parts, name = {}, None
    for line in text.splitlines(keepends=True):
        m = re.match(r'^\[(\w+)\]', line)
        if m: name = m.group(1)
        parts.setdefault(name, []).append(line)
    return parts
run, shipped = sections(open(run_path).read()), sections(open(shipped_path).read())
for name in ("stages", "regularizer", "scoring"):
    run[name] = shipped[name]
keys = {l.split('=')[0].strip() for l in run["implicit"] if '=' in l}
extra = [l for l in shipped["implicit"] if '=' in l and l.split('=')[0].strip() not in keys]
body = [l for l in run["implicit"] if l.strip()]
run["implicit"] = body + extra + ["\n"]
open(run_path, "w").write("".join("".join(v) for v in run.values()))
PY
    mv "$run.tmp" "$run"
  fi
  if [[ ! -f $run/checkpoints/final.pt ]]; then
    "$BIN/arapd-train" --resume --out "$run" --stage all
  fi
  json="scripts/experiments/implicit-runs/$family-implicit-all.json"
  if [[ ! -f $json ]]; then
    "$BIN/arapd-eval" --run "$run" --samples "$SAMPLES" --reference "$REFERENCE" --threads 1 \
      --json "$json.tmp"
    mv "$json.tmp" "$json"
  fi
done
