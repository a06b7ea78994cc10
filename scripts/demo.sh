#!/usr/bin/env bash
# Installs what is missing, builds, and runs the main job that exists so far:
#   1. arapd-data makes the built-in `human` and `animal` collections (200 shapes each, ~1500
#      vertices), their point-cloud variants, and exports a few shapes as PLY for any viewer;
#   2. arapd-demo runs every geometry kernel on a shape and two deformations of it.
# Then it prints where the results are. Training (issue 4) will replace step 2.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
out="${1:-$root/out/demo}"
"$root/scripts/install-deps.sh"
"$root/scripts/build.sh" arapd-demo arapd-data
bin="${ARAPD_BUILD_DIR:-$root/build}/apps"
mkdir -p "$out"
for family in human animal; do
  "$bin/arapd-data" make "$family" --count 200 --vertices 1500 --seed 1 --out "$out/$family" --overwrite
  "$bin/arapd-data" validate "$out/$family"
  "$bin/arapd-data" points --in "$out/$family" --out "$out/$family-points" --points 2048 --seed 1 --overwrite
  "$bin/arapd-data" export "$out/$family" --format ply --shapes 0,50,100,150 --out "$out/$family-ply" --overwrite
done
"$bin/arapd-data" info "$out/human"
"$bin/arapd-demo" --out "$out/kernels"
echo
echo "results in $out/:"
echo "  human/, animal/               dataset folders (manifest.json, template.ply, vertices.npy, params.npy, split.json, body model)"
echo "  human-points/, animal-points/ point-cloud variants (points.npy, normals.npy)"
echo "  human-ply/, animal-ply/       four shapes of each as PLY, for any mesh viewer"
echo "  kernels/                      arapd-demo meshes and summary.json"
