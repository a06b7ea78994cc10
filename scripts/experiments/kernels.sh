#!/usr/bin/env bash
# Issue 17: the geometry kernels on every ISA path and at 1 and 2 threads, with the peers of
# /work/shared/bench/peers.py measured in the same session, one after the other (never two at
# once: the ratios are what count). Resumable: a finished measurement (its JSON or text file) is
# kept, so a killed run continues where it stopped.
#   scripts/experiments/kernels.sh                 everything (~15 minutes on 2 cores)
#   OUT=folder (default out/experiments/kernels) FAMILIES=distances,... ISAS="avx2" THREADS="1"
#   PEER_CASES=c (default abcde: peers.py's cases; c is marching cubes)
#   MATRIX=2000: also one call of the 2000 x 2000 cost matrix per ISA path at 2 threads (minutes)
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
out=${OUT:-$root/out/experiments/kernels}
families=${FAMILIES:-distances,marching_cubes,optimal_transport,percentile,rotations}
bench=${ARAPD_BUILD_DIR:-$root/build}/apps/arapd-bench
mkdir -p "$out"
"$root/scripts/build.sh" arapd-bench >/dev/null
lscpu | grep -E "Model name|^Flags" | sed 's/^/# /' | cut -c1-400 >"$out/cpu.txt"
for isa in ${ISAS:-avx512 avx2 generic}; do
  for threads in ${THREADS:-1 2}; do
    json=$out/bench-$isa-t$threads.json
    [[ -f $json ]] && continue
    ARAPD_ISA=$isa "$bench" --gpu-backend cpu --only "$families" --threads "$threads" \
      --json "$json.part" | tee "$out/bench-$isa-t$threads.txt"
    mv "$json.part" "$json"
  done
done
if [[ -n ${MATRIX:-} ]]; then
  for isa in ${ISAS:-avx512 avx2 generic}; do
    json=$out/bench-$isa-matrix.json
    [[ -f $json ]] && continue
    ARAPD_ISA=$isa "$bench" --gpu-backend cpu --only distances --threads 2 \
      --cost-matrix "$MATRIX" --json "$json.part" | tee "$out/bench-$isa-matrix.txt"
    mv "$json.part" "$json"
  done
fi
if [[ ! -f $out/peers.txt ]]; then
  /usr/bin/python3 "$root/../shared/bench/peers.py" --cases "${PEER_CASES:-abcde}" \
    --json "$out/peers.json.part" |
    tee "$out/peers.txt.part"
  mv "$out/peers.json.part" "$out/peers.json"
  mv "$out/peers.txt.part" "$out/peers.txt"
fi
echo "kernels: results in $out"
