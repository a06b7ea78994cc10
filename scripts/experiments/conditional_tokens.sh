#!/usr/bin/env bash
# Conditional training step cost against the number of condition tokens, one thread, and the
# unconditional Stage I diffusion of the same network (configs/small.toml, human, 198 codes).
#
#   scripts/experiments/conditional_tokens.sh   (SRC: a small-config run with final.pt; DATA: its data)
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
b="${ARAPD_BUILD_DIR:-$root/build}/apps"
src="${SRC:-$root/runs/protocol/carry/runs/human-ARAPDiffusion-seed2}"
data="${DATA:-$root/runs/protocol/carry/data/human}"
tmp=$(mktemp -d)
for t in 4 8 16; do
  r=$tmp/sweep$t; rm -rf $r; mkdir -p $r/checkpoints; cp $src/config.toml $src/run.json $r/; cp $src/checkpoints/final.pt $r/checkpoints/
  $b/arapd-train --stage conditional --run $r --set conditional.width=64 --set conditional.epochs=8 --set conditional.rounds=1 --set conditional.round_epochs=4 --set conditional.tokens=$t --plain > $r.log 2>&1
  python3 - $r $t <<'PY'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1] + "/conditional/log.jsonl")]
data = [r for r in rows if r.get("stage") == "conditional" and r.get("phase") == "data"][2:]
rnd = [r for r in rows if r.get("stage") == "conditional" and r.get("phase") == "round"]
draw = [r for r in rows if r.get("event") == "p_sync^c"][0]
print(f"tokens {sys.argv[2]}: data epochs {sum(r['codes_per_s'] for r in data)/len(data):.0f} codes/s, "
      f"round epochs (data + weighted synthetic) {sum(r['seconds'] for r in rnd)/len(rnd):.2f} s/epoch, "
      f"p_sync^c draw of {draw['codes']} codes {draw['sample_seconds']:.2f} s, scoring {draw['score_seconds']:.3f} s")
PY
done
r=$tmp/sweep-uncond; rm -rf $r
$b/arapd-train --config "$root/configs/small.toml" --data "$data" --out $r --set autoencoder.epochs=0 --set diffusion.epochs=8 --plain > $r.log 2>&1
python3 - $r <<'PY'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1] + "/log.jsonl")]
d = [r for r in rows if r.get("phase") == "diffusion" and "codes_per_s" in r][2:]
print(f"unconditional Stage I diffusion (same denoiser): {sum(r['codes_per_s'] for r in d)/len(d):.0f} codes/s")
PY
