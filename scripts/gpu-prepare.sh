#!/usr/bin/env bash
# Run HERE (the Debian 12 development machine), before scripts/gpu-check.sh goes to a GPU
# machine: downloads the Debian packages that a bare GPU machine (CUDA, CMake, a compiler and
# PyTorch, nothing to download) lacks for configuring and building arapd with
# scripts/gpu-build.sh, into .gpudeps/ (ignored through .git/info/exclude, carried by the device
# tool: `carry: [".gpudeps"]`). Nothing is installed here.
#
# The list is what cmake/arapd_*.cmake finds when assimp is switched off:
#   Eigen3, OpenMesh (+ its shared libraries), nanoflann, LEMON (static), nlohmann_json,
#   toml++ (+ its shared library), CLI11, GoogleTest (static libraries + CMake config), and for
#   the Vulkan backend on the NVIDIA card (issue 6's GPU figures) the Vulkan loader, headers and
#   glslangValidator.
# OpenMP comes with the GPU machine's GCC, LibTorch with its PyTorch, CUDA with its toolkit.
# Also the BVH clips of assimp-testmodels (see below).
set -euo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
dest="$root/.gpudeps"
packages=(
  libeigen3-dev        # geometry: Eigen (header-only, Eigen3Config.cmake)
  libopenmesh-dev      # geometry: OpenMesh headers and OpenMeshConfig.cmake ...
  libopenmesh1         # ... and libOpenMeshCore/Tools.so
  libnanoflann-dev     # geometry: KD-trees (header-only)
  liblemon-dev         # geometry: network simplex (liblemon.a, lemonConfig.cmake)
  nlohmann-json3-dev   # geometry, apps: JSON (header-only)
  libtomlplusplus-dev  # learn: TOML configs (headers, tomlplusplusConfig.cmake) ...
  libtomlplusplus3     # ... and libtomlplusplus.so.3
  libcli11-dev         # apps: CLI11 (header-only)
  libgtest-dev         # tests: libgtest.a, libgtest_main.a, GTestConfig.cmake
  libvulkan-dev        # gpu: Vulkan headers with vulkan_raii.hpp, libvulkan.so ...
  libvulkan1           # ... the loader (the NVIDIA driver there brings the ICD) ...
  glslang-tools        # ... and glslangValidator (only libstdc++ needed) for shaders/
)

grep -qxF '/.gpudeps/' "$root/.git/info/exclude" 2>/dev/null ||
  echo '/.gpudeps/' >>"$root/.git/info/exclude"
rm -rf "$dest"
mkdir -p "$dest"
cd "$dest"
if ! apt-get download "${packages[@]}" >/dev/null 2>&1; then
  echo "gpu-prepare: apt-get download failed; refreshing the package lists once" >&2
  apt-get update -qq
  apt-get download "${packages[@]}"
fi
# The built-in human family (and the CTest fixtures that make one) reads CMU motion-capture
# clips from /usr/share/assimp/models/BVH (Debian: assimp-testmodels, 74 MB installed): carry the
# BVH folder alone (~8 MB). gpu-build.sh puts it there when the GPU machine lacks it. The MD2
# models are left behind on purpose: the GPU build has no assimp, and their tests skip without
# the files.
bvh=/usr/share/assimp/models/BVH
if [[ ! -f "$bvh/01_01.bvh" ]]; then
  echo "gpu-prepare: $bvh/01_01.bvh is missing (scripts/install-deps.sh installs assimp-testmodels)" >&2
  exit 1
fi
mkdir -p assimp-models
cp -r "$bvh" assimp-models/
count=$(ls ./*.deb | wc -l)
size=$(du -sk . | cut -f1)
if [[ $count -ne ${#packages[@]} ]]; then
  echo "gpu-prepare: expected ${#packages[@]} .deb files, got $count" >&2
  exit 1
fi
if [[ $size -gt 40960 ]]; then
  echo "gpu-prepare: .gpudeps is ${size} KiB, over the 40 MiB budget of the carried tree" >&2
  exit 1
fi
echo "gpu-prepare: $count packages, ${size} KiB in $dest"
