#!/usr/bin/env bash
# The one prepared device check of issue 7, run on a GPU machine through the device tool, after
# scripts/gpu-prepare.sh here:
#   run(command="scripts/gpu-check.sh", carry=[".gpudeps"], timeout_s=590)
# Steps, each under its own time limit so the logs come back even when one overruns:
#   1. scripts/gpu-build.sh, build only                        <= 300 s (learn/ dominates)
#   2. ctest -R 'cuda|gpu' (the CUDA tests run, not skip)      <=  45 s
#   3. arapd-bench --gpu-backend cpu,cuda --quick --validate   <=  30 s,
#      cpu,vulkan on the NVIDIA card (issue 6)                  <=  45 s,
#      and the cuda rows at full size (percentile, rotations, marching cubes, distances) <= 85 s
#   4. a short arapd-train --stage all on configs/demo.toml    <=  75 s (with arapd-data)
#   5. the rest of the CTest suite, in the time left of the 540 s budget
# So the wall time stays under 9 minutes on 16 cores. Results go to ${OUT:-/tmp/out} as 8 files
# (the device tool's limit): summary.txt, build.log, ctest.log, timings.log, bench.log,
# bench-quick.json, bench-cuda.json, train.log. Exits non-zero when any step failed;
# summary.txt says which. A second call of scripts/gpu-build.sh alone runs the whole suite.
set -uo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
out="${OUT:-/tmp/out}"
build="${ARAPD_GPU_BUILD:-$root/build-gpu}"
mkdir -p "$out"
summary="$out/summary.txt"
: >"$summary"
failed=0
note() { echo "gpu-check: $*" | tee -a "$summary"; }
# step NAME LIMIT_S LOG COMMAND...: runs COMMAND under `timeout`, appending to LOG.
step() {
  local name=$1 limit=$2 log=$3
  shift 3
  local t0=$SECONDS
  timeout "$limit" "$@" >>"$log" 2>&1
  local rc=$?
  note "$name: exit $rc after $((SECONDS - t0)) s"
  [[ $rc -eq 0 ]] || failed=1
  return $rc
}

{ nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader || true; } \
  >>"$summary" 2>&1
note "cores: $(nproc)"

# 1. Build (tests run in step 2).
if ! step build 300 "$out/build.log" env SKIP_TESTS=1 "$root/scripts/gpu-build.sh"; then
  tail -40 "$out/build.log" >>"$summary"
  exit 1
fi
export LD_LIBRARY_PATH="${ARAPD_DEPS_DIR:-/tmp/arapd-deps}/usr/lib/x86_64-linux-gnu${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
jobs=$(nproc)

# 2. The CUDA and gpu tests (the rest of the suite is step 5).
cd "$build"
step ctest-cuda-gpu 45 "$out/ctest.log" ctest --output-on-failure -j "$jobs" -R 'cuda|gpu'

# 3. arapd-bench: the validated ratio table, then the cuda rows at full size (issue 7 targets).
bench="$build/apps/arapd-bench"
step bench-quick 30 "$out/bench.log" "$bench" --gpu-backend cpu,cuda --quick --validate \
  --only percentile,rotations,marching_cubes,distances \
  --json "$out/bench-quick.json"
# The Vulkan backend on the same card (issue 6's NVIDIA figures), beside the cpu backend; skipped
# by arapd-bench with a message when the build or the machine has no Vulkan.
export VK_DRIVER_FILES="${VK_DRIVER_FILES:-/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json}"
[[ -f "$VK_DRIVER_FILES" ]] || unset VK_DRIVER_FILES
step bench-vulkan 45 "$out/bench.log" "$bench" --gpu-backend cpu,vulkan \
  --only percentile,rotations,marching_cubes,distances
# Full size, the 2000 x 2000 Chamfer matrix included (it was a CUDA test's timing before; timings
# live in arapd-bench only): the 40 s of the old timing step go to this one.
step bench-cuda 85 "$out/bench.log" "$bench" --gpu-backend cuda \
  --only percentile,rotations,marching_cubes,distances --json "$out/bench-cuda.json"

# 4. A short --stage all run of configs/demo.toml (shortened through --set) with networks and
# kernels on CUDA.
data=/tmp/arapd-check/human
run=/tmp/arapd-check/run
rm -rf /tmp/arapd-check
step data 15 "$out/train.log" "$build/apps/arapd-data" make human --count 200 --vertices 1500 \
  --seed 1 --out "$data" --overwrite
step train 60 "$out/train.log" "$build/apps/arapd-train" --config "$root/configs/demo.toml" \
  --data "$data" --out "$run" --stage all --gpu-backend cuda \
  --set run.threads=0 --set autoencoder.epochs=20 --set diffusion.epochs=40 \
  --set stages.rounds=1 --set stages.eval_samples=16 --set stages.eval_fits=4
tail -5 "$out/train.log" >>"$summary"

# 5. The rest of the suite in the time left. apps.train_no_cuda expects `--gpu-backend cuda` to
# fail, which it must not where CUDA works, so it is left out here.
left=$((540 - SECONDS))
if [[ $left -gt 30 ]]; then
  step ctest-rest "$left" "$out/ctest.log" ctest --output-on-failure -j "$jobs" \
    -E 'cuda|gpu|apps.train_no_cuda'
else
  note "ctest-rest: skipped, ${left} s left of the budget"
fi

note "$([[ $failed -eq 0 ]] && echo 'all steps passed' || echo 'some steps FAILED')"
exit $failed
