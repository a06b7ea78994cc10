#!/usr/bin/env bash
# Installs what is missing, builds, and runs the main job:
#   1. arapd-data makes the built-in `human` and `animal` collections (2200 shapes each: 1980
#      train / 220 test, 1500 vertices), their point-cloud variants, and exports a few shapes as
#      PLY for any viewer;
#   2. arapd-train runs ARAPDiffusion (`--stage all`: Stage I, mesh autoencoder + EDM latent
#      diffusion, then the rounds of Stage II decoder and Stage III diffusion refinement) on
#      `human` with configs/demo.toml (about 13 minutes on one core: e_r ~9.6 mm; issue 15); a
#      finished run is kept, a killed one resumed;
#   3. arapd-sample draws 8 random shapes, interpolates between two training shapes and
#      reconstructs a test shape with its per-vertex error;
#   4. arapd-eval measures the run: e_r on the test shapes, e_t, d_W, d_n and the r_deform
#      correlation on 200 generated shapes (the paper's Table 1 metrics; table + JSON);
#   5. arapd-train --stage conditional trains a conditional model on the run's fixed decoder
#      (partial views of the training shapes as conditions; paper section "Conditional
#      Generation"), and arapd-complete completes a held-out partial view of a test shape;
#   6. arapd-demo runs every geometry kernel on a shape and two deformations of it;
#   7. arapd-report writes an HTML report of all of it (3-D galleries, training curves, the
#      eval table; docs/report.md), with PNG renders when Chromium is installed.
# Then it prints where the results are and the path of the report's index.html.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
out="${1:-$root/out/demo}"
"$root/scripts/install-deps.sh"
"$root/scripts/build.sh" arapd-demo arapd-data arapd-train arapd-sample arapd-eval arapd-complete \
  arapd-report
bin="${ARAPD_BUILD_DIR:-$root/build}/apps"
mkdir -p "$out"
for family in human animal; do
  "$bin/arapd-data" make "$family" --count 2200 --vertices 1500 --seed 1 --out "$out/$family" --overwrite
  "$bin/arapd-data" validate "$out/$family"
  "$bin/arapd-data" points --in "$out/$family" --out "$out/$family-points" --points 2048 --seed 1 --overwrite
  "$bin/arapd-data" export "$out/$family" --format ply --shapes 0,50,100,150 --out "$out/$family-ply" --overwrite
done
"$bin/arapd-data" info "$out/human"

run="$out/run-human"
if [[ -f "$run/checkpoints/final.pt" ]]; then
  echo "demo: $run has finished; keeping it (delete the folder to train again)"
elif [[ -f "$run/checkpoints/last.pt" ]]; then
  "$bin/arapd-train" --resume --stage all --out "$run"
else
  rm -rf "$run"
  "$bin/arapd-train" --config "$root/configs/demo.toml" --data "$out/human" --out "$run" --stage all
fi
test_shape=$(python3 -c "import json,sys;print(json.load(open(sys.argv[1]))['test'][0])" "$out/human/split.json")
"$bin/arapd-sample" --run "$run" --n 8 --seed 1 --out "$out/samples" --overwrite
"$bin/arapd-sample" --run "$run" --interpolate 0 50 --steps 6 --out "$out/interpolation" --overwrite
"$bin/arapd-sample" --run "$run" --reconstruct "$test_shape" --out "$out/reconstruction" --overwrite
"$bin/arapd-eval" --run "$run" --samples 200 --et-samples 50 --seed 1 --json "$out/eval.json"
if [[ -f "$run/conditional/final.pt" ]]; then
  echo "demo: $run/conditional has finished; keeping it"
elif [[ -f "$run/conditional/last.pt" ]]; then
  "$bin/arapd-train" --stage conditional --run "$run" --resume
else
  rm -rf "$run/conditional"
  "$bin/arapd-train" --stage conditional --run "$run"
fi
"$bin/arapd-complete" --run "$run" --reconstruct-test --shapes 1 --n 8 --seed 1 --out "$out/completion" --overwrite
"$bin/arapd-demo" --out "$out/kernels"
png=()
if command -v chromium >/dev/null 2>&1; then png=(--png); fi
"$bin/arapd-report" --run "$run" --samples "$out/samples" "$out/interpolation" "$out/reconstruction" \
  --eval "$out/eval.json" --out "$out/report" --overwrite "${png[@]}"
echo
echo "results in $out/:"
echo "  human/, animal/               dataset folders (manifest.json, template.ply, vertices.npy, params.npy, split.json, body model)"
echo "  human-points/, animal-points/ point-cloud variants (points.npy, normals.npy)"
echo "  human-ply/, animal-ply/       four shapes of each as PLY, for any mesh viewer"
echo "  run-human/                     the run: config.toml, log.jsonl (per epoch and round), checkpoints/{stage1,round_NN,final}.pt"
echo "  samples/                      8 random shapes (sample_XXX.ply) and their codes.npy"
echo "  interpolation/                6 shapes from training shape 0 to 50 through latent space"
echo "  reconstruction/               test shape $test_shape, its reconstruction and vertex_error.npy"
echo "  eval.json                     arapd-eval's metrics (the table above), per-shape values"
echo "  completion/                   8 completions of a held-out partial view of test shape $test_shape (scan.ply, ground_truth.ply, completion_000.ply, completion_001.ply, ..., scan_distance.npy, summary.json)"
echo "  kernels/                      arapd-demo meshes and summary.json"
echo "  report/                       the HTML report (open index.html from disk; png/ holds renders when Chromium is installed)"
echo
echo "report: $out/report/index.html"
