#!/usr/bin/env bash
# Installs what is missing, builds, and runs the main job that exists so far: arapd-demo makes a
# shape and a deformed copy, runs every geometry kernel on them, writes the meshes and a JSON
# summary, and prints where they are. Later issues replace this with the training pipeline.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
out="${1:-$root/out/demo}"
"$root/scripts/install-deps.sh"
"$root/scripts/build.sh" arapd-demo
build="${ARAPD_BUILD_DIR:-$root/build}"
"$build/apps/arapd-demo" --out "$out"
