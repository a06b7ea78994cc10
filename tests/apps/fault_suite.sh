#!/usr/bin/env bash
# The fault suite of issue 22 (apps.fault_*): each case runs the programs under one fault and
# asserts the exit code, the message, and that no partial output is left behind.
#   fault_suite.sh CASE BIN WORK DATA RUN CONFIG
# BIN: the folder of the programs; WORK: a scratch folder (emptied first); DATA: a tiny mesh
# dataset; RUN: a finished Stage I run on it; CONFIG: configs/tiny.toml.
# Full and read-only disks are small tmpfs mounts, which need root (CI runs as root here);
# without it those cases exit 77, which CTest reports as skipped. The unit tests
# (tests/geometry/core/file_util_test.cpp) cover the same writers without root, through a
# file-size limit.
set -uo pipefail
case_name=$1 bin=$2 work=$3 data=$4 run=$5 config=$6
# A case killed by its timeout leaves its mounts behind; the next run removes them first.
if command -v findmnt >/dev/null; then
  findmnt -rn -o TARGET | grep "^$work/" | sort -r | while read -r m; do umount "$m"; done
fi
rm -rf "$work" && mkdir -p "$work" || exit 1
mounts=()
cleanup() {
  for m in "${mounts[@]}"; do umount "$m" 2>/dev/null; done
}
trap cleanup EXIT

fail() {
  echo "FAIL ($case_name): $*"
  exit 1
}

# expect CODE REGEX CMD...: runs CMD, prints its output, checks the exit code and the output.
expect() {
  local code=$1 regex=$2
  shift 2
  local out rc
  out=$("$@" 2>&1)
  rc=$?
  printf '%s\n' "$out" | tail -n 15
  [[ $rc == "$code" ]] || fail "exit code $rc, expected $code: $*"
  [[ $out =~ $regex ]] || fail "output does not match /$regex/: $*"
  [[ $out =~ "terminate called"|"filesystem error"|"Success" ]] && fail "a raw error in: $*"
  return 0
}

# Nothing half-written anywhere under DIR: no temporary file or staging folder.
no_leftovers() {
  local found
  found=$(find "$1" \( -name '*.tmp*' -o -name '*tmp-arapd*' -o -name '*.old*' \) -print)
  [[ -z $found ]] || fail "left behind: $found"
}

absent() { [[ ! -e $1 ]] || fail "'$1' exists (partial output)"; }

# mount_tmpfs DIR SIZE [ro]: a small file system at DIR, or exit 77 (skipped) without root.
mount_tmpfs() {
  mkdir -p "$1"
  local options="size=$2"
  [[ ${3:-} == ro ]] && options+=",ro"
  if ! mount -t tmpfs -o "$options" tmpfs "$1" 2>/dev/null; then
    echo "skipped: cannot mount a tmpfs (needs root)"
    exit 77
  fi
  mounts+=("$1")
}

# fill DIR KIB: fills the file system of DIR until about KIB KiB are left.
fill() {
  local free_kib
  free_kib=$(df -k --output=avail "$1" | tail -n 1)
  local blocks=$(((free_kib - $2) / 4))
  ((blocks > 0)) && dd if=/dev/zero of="$1/filler" bs=4k count=$blocks status=none 2>/dev/null
  return 0
}

full='No space left on device'
tiny=(--config "$config" --data "$data")

case $case_name in
  disk_full_train_first)
    # The first checkpoint does not fit: the run folder never appears, nothing is left.
    mount_tmpfs "$work/disk" 4m
    fill "$work/disk" 40
    expect 1 "cannot write .*$full" "$bin/arapd-train" "${tiny[@]}" --out "$work/disk/run"
    absent "$work/disk/run"
    no_leftovers "$work/disk"
    ;;
  disk_full_train_later)
    # A later checkpoint does not fit: exit 1 with the reason, the previous checkpoint kept,
    # --resume on the still-full disk fails the same clean way, and goes on once there is room.
    mount_tmpfs "$work/disk" 16m
    cp -r "$run" "$work/disk/run"
    cp "$run/checkpoints/last.pt" "$work/last.pt"
    fill "$work/disk" 40
    for attempt in 1 2; do
      expect 1 "cannot write .*$full" "$bin/arapd-train" --resume --out "$work/disk/run" \
        --stage all
      cmp -s "$work/last.pt" "$work/disk/run/checkpoints/last.pt" || fail "last.pt changed"
      no_leftovers "$work/disk"
    done
    rm "$work/disk/filler"
    expect 0 "alternation done" "$bin/arapd-train" --resume --out "$work/disk/run" --stage all
    ;;
  disk_full_export)
    mount_tmpfs "$work/disk" 4m
    fill "$work/disk" 24
    for format in "ply" "ply --binary" "obj"; do
      # shellcheck disable=SC2086
      expect 1 "cannot write .*$full" "$bin/arapd-data" export "$data" --format $format \
        --out "$work/disk/export"
      absent "$work/disk/export"
      no_leftovers "$work/disk"
    done
    ;;
  disk_full_data)
    mount_tmpfs "$work/disk" 4m
    fill "$work/disk" 24
    expect 1 "cannot write .*$full" "$bin/arapd-data" make human --count 12 --vertices 300 \
      --seed 3 --out "$work/disk/data"
    absent "$work/disk/data"
    no_leftovers "$work/disk"
    ;;
  disk_full_sample)
    mount_tmpfs "$work/disk" 4m
    fill "$work/disk" 24
    expect 1 "cannot write .*$full" "$bin/arapd-sample" --run "$run" --interpolate 0 1 \
      --steps 30 --out "$work/disk/interpolation"
    absent "$work/disk/interpolation"
    expect 1 "cannot write .*$full" "$bin/arapd-sample" --run "$run" --n 30 \
      --out "$work/disk/samples"
    absent "$work/disk/samples"
    no_leftovers "$work/disk"
    ;;
  disk_full_eval)
    mount_tmpfs "$work/disk" 1m
    fill "$work/disk" 0
    expect 1 "cannot write .*$full" "$bin/arapd-eval" --run "$run" --samples 4 \
      --et-samples 0 --opt-iterations 0 --json "$work/disk/eval.json"
    absent "$work/disk/eval.json"
    no_leftovers "$work/disk"
    ;;
  disk_full_report)
    mount_tmpfs "$work/disk" 4m
    fill "$work/disk" 100
    expect 1 "cannot write .*$full" "$bin/arapd-report" --run "$run" --out "$work/disk/report"
    absent "$work/disk/report"
    no_leftovers "$work/disk"
    ;;
  read_only)
    mount_tmpfs "$work/ro" 1m ro
    expect 1 "Read-only file system" "$bin/arapd-sample" --run "$run" --n 2 --out "$work/ro/s"
    expect 1 "Read-only file system" "$bin/arapd-data" export "$data" --out "$work/ro/e"
    expect 1 "Read-only file system" "$bin/arapd-train" "${tiny[@]}" --out "$work/ro/run"
    absent "$work/ro/s"
    absent "$work/ro/e"
    absent "$work/ro/run"
    ;;
  kill_stage_II | kill_stage_III)
    # kill -9 in the middle of Stage II (phase "decoder") or Stage III ("latent"), then
    # --resume: the run ends as the uninterrupted one, sample for sample.
    phase=decoder
    [[ $case_name == kill_stage_III ]] && phase=latent
    longer=(--stage all --set stages.rounds=1 --set stages.autoencoder_epochs=30
      --set stages.diffusion_epochs=30)
    expect 0 "alternation done" "$bin/arapd-train" "${tiny[@]}" "${longer[@]}" --out "$work/ref"
    "$bin/arapd-train" "${tiny[@]}" "${longer[@]}" --out "$work/killed" >"$work/killed.out" 2>&1 &
    pid=$!
    for _ in $(seq 1 3000); do
      grep -q "\"phase\":\"$phase\"" "$work/killed/log.jsonl" 2>/dev/null && break
      sleep 0.01
    done
    kill -9 $pid 2>/dev/null
    wait $pid
    rc=$?
    [[ $rc == 137 ]] || fail "the run ended with $rc before the kill (phase $phase too short)"
    # The kill lands in $phase; the resume starts from the last checkpoint before it, which may
    # be the end of the previous phase when the kill came before the phase's first checkpoint.
    expect 0 "resuming .* at [a-z]+ epoch [0-9]+.*alternation done" "$bin/arapd-train" --resume \
      --out "$work/killed"
    for r in ref killed; do
      expect 0 "wrote 3 random shapes" "$bin/arapd-sample" --run "$work/$r" --n 3 --seed 5 \
        --out "$work/$r-samples"
    done
    cmp "$work/ref-samples/codes.npy" "$work/killed-samples/codes.npy" ||
      fail "the resumed run samples other codes than the uninterrupted one"
    cmp "$work/ref-samples/sample_002.ply" "$work/killed-samples/sample_002.ply" ||
      fail "the resumed run decodes other shapes than the uninterrupted one"
    no_leftovers "$work"
    ;;
  kill_eval | kill_sample)
    # kill -9 while the program works: no output appears; the next run cleans up and succeeds.
    if [[ $case_name == kill_eval ]]; then
      cmd=("$bin/arapd-eval" --run "$run" --samples 400 --json "$work/eval.json")
      out="$work/eval.json"
    else
      cmd=("$bin/arapd-sample" --run "$run" --n 20000 --out "$work/samples")
      out="$work/samples"
    fi
    "${cmd[@]}" >"$work/killed.out" 2>&1 &
    pid=$!
    # eval: well into its work; sample: in the middle of writing its meshes
    for _ in $(seq 1 3000); do
      if [[ $case_name == kill_eval ]]; then
        grep -q . "$work/killed.out" && break
      else
        [[ -e $work/.samples.tmp-arapd-sample/sample_010.ply ]] && break
      fi
      sleep 0.01
    done
    sleep 0.5
    kill -9 $pid 2>/dev/null
    wait $pid
    rc=$?
    [[ $rc == 137 ]] || fail "the program ended with $rc before the kill"
    absent "$out"
    if [[ $case_name == kill_sample ]]; then
      expect 0 "wrote 2 random shapes" "$bin/arapd-sample" --run "$run" --n 2 --out "$out"
      no_leftovers "$work"
    fi
    ;;
  concurrent_resume)
    # Two --resume of one run: the second is refused naming the first's PID and writes nothing.
    cp -r "$run" "$work/run"
    # Rounds long enough to be caught at work (epoch counts are not architecture: resume takes
    # them from the run's config.toml).
    sed -i -E 's/^(autoencoder_epochs|diffusion_epochs) = [0-9]+/\1 = 40/' "$work/run/config.toml"
    "$bin/arapd-train" --resume --out "$work/run" --stage all >"$work/first.out" 2>&1 &
    pid=$!
    for _ in $(seq 1 3000); do
      grep -q "resuming" "$work/first.out" && break
      sleep 0.01
    done
    lines=$(wc -l <"$work/run/log.jsonl")
    expect 2 "is in use by process $pid" "$bin/arapd-train" --resume --out "$work/run" \
      --stage all
    wait $pid || fail "the first run failed: $(tail -n 5 "$work/first.out")"
    grep -q "alternation done" "$work/first.out" || fail "the first run did not finish"
    # Every line of the log is the first run's: no epoch of a phase and round logged twice.
    dups=$(python3 -c '
import json, sys
seen = set()
for line in open(sys.argv[1]):
    r = json.loads(line)
    if "epoch" in r and "event" not in r:
        key = (r.get("stage"), r.get("phase"), r.get("round"), r["epoch"])
        if key in seen: print(key)
        seen.add(key)' "$work/run/log.jsonl") || fail "log.jsonl is not JSON lines"
    [[ -z $dups ]] || fail "duplicated log lines: $dups"
    ((lines > 0)) || fail "no log"
    ;;
  concurrent_fresh)
    # Two new trainings into one --out: exactly one trains, the other is refused cleanly.
    "$bin/arapd-train" "${tiny[@]}" --out "$work/run" >"$work/a.out" 2>&1 &
    a=$!
    "$bin/arapd-train" "${tiny[@]}" --out "$work/run" >"$work/b.out" 2>&1 &
    b=$!
    wait $a
    ra=$?
    wait $b
    rb=$?
    cat "$work/a.out" "$work/b.out" | tail -n 20
    if [[ $ra == 0 ]]; then loser="$work/b.out" rl=$rb; else loser="$work/a.out" rl=$ra; fi
    [[ $ra == 0 || $rb == 0 ]] || fail "neither run trained ($ra, $rb)"
    [[ $rl == 2 ]] || fail "the second run exited $rl, expected 2"
    grep -Eq "is being trained by process [0-9]+|exists and is not empty" "$loser" ||
      fail "the refusal does not say why"
    grep -q "filesystem error" "$loser" && fail "a raw filesystem error"
    no_leftovers "$work"
    ;;
  corrupt_run_json)
    cp -r "$run" "$work/run"
    echo '{"data": ' >"$work/run/run.json"
    expect 2 "run\.json' is not valid JSON" "$bin/arapd-train" --resume --out "$work/run"
    expect 2 "run\.json' is not a valid run\.json" "$bin/arapd-sample" --run "$work/run" --n 1 \
      --out "$work/s"
    absent "$work/s"
    ;;
  *)
    fail "unknown case"
    ;;
esac
echo "ok: $case_name"
