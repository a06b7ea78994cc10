#!/usr/bin/env bash
# Installs the Debian packages arapd needs (DESIGN.md section 8). Idempotent: packages already
# installed are left alone, and nothing runs apt-get when all are present.
#
#   scripts/install-deps.sh            build + test dependencies
#   scripts/install-deps.sh --peers    also the Python peers timed by docs/benchmarks.md
#
# The list grows with the code: each package is here because something in the tree uses it.
set -euo pipefail

packages=(
  build-essential cmake ccache clang-format pkg-config
  libeigen3-dev      # geometry: dense and sparse linear algebra
  libopenmesh-dev    # geometry: mesh I/O (OBJ/PLY/OFF), later quadric decimation
  libnanoflann-dev   # geometry: KD-trees for Chamfer/Hausdorff
  liblemon-dev       # geometry: network simplex for exact optimal transport
  libassimp-dev      # geometry: MD2 (vertex-animated) import
  assimp-testmodels  # built-in human family: CMU motion capture BVH clips; MD2 test models
  libgtest-dev       # tests
  python3-numpy      # tests: .npy files must round-trip with numpy
  libcli11-dev       # apps: command-line parsing
  nlohmann-json3-dev # geometry + apps: manifests, JSON output
  libvulkan-dev      # gpu: Vulkan loader, headers and the vk::raii C++ bindings
  mesa-vulkan-drivers # gpu: lavapipe, the CPU Vulkan device the GPU tests run on
  glslang-tools      # gpu: glslangValidator compiles shaders/*.comp to SPIR-V at build time
  libtorch-dev       # learn: LibTorch 1.13 (CPU) for the networks
  libopenblas0-openmp # learn: an optimized BLAS behind LibTorch's libblas.so.3 (Debian's default
                     # reference BLAS makes a 128-wide MLP step ~5x slower); the OpenMP build
                     # shares LibTorch's thread pool instead of oversubscribing the cores
  libtomlplusplus-dev # learn: TOML training configs
  libjs-three        # apps: arapd-report's 3-D viewer (three.js r111, classic scripts, copied into reports)
  libjs-chart.js     # apps: arapd-report's training curves (Chart.js 3)
  chromium           # apps: arapd-report --png renders and the headless-browser tests of the report
)
peers=(python3 python3-scipy python3-skimage python3-pot python3-torch python3-vtk9 python3-open3d)

want=("${packages[@]}")
if [[ "${1:-}" == "--peers" ]]; then want+=("${peers[@]}"); fi

missing=()
for p in "${want[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if [[ ${#missing[@]} -eq 0 ]]; then
  echo "install-deps: all ${#want[@]} packages present"
  exit 0
fi

echo "install-deps: installing ${missing[*]}"
if [[ $(id -u) -ne 0 ]]; then
  if command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then
    SUDO=sudo
  else
    echo "install-deps: these Debian packages are missing: ${missing[*]}" >&2
    echo "install-deps: run this script as root (or with passwordless sudo) to install them" >&2
    exit 1
  fi
else
  SUDO=
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
echo "install-deps: done"
