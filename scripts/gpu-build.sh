#!/usr/bin/env bash
# Run THERE (a bare GPU machine: CUDA, CMake, a compiler and PyTorch; nothing can be downloaded):
# configures, builds and tests arapd with the CUDA backend on, from the working tree plus the
# Debian packages that scripts/gpu-prepare.sh put into .gpudeps/ here. Exits non-zero when a
# step fails (configure, build or any test).
#
#   scripts/gpu-build.sh                 configure, build everything, run the whole CTest suite
#
# Settings (environment):
#   ARAPD_DEPS_DIR   where the .deb files are unpacked (dpkg -x, never into /); /tmp/arapd-deps
#   ARAPD_GPU_BUILD  build folder; <repo>/build-gpu
#   TORCH_PREFIX     LibTorch's CMake prefix; default: the PyTorch package's own
#                    (python3 -c 'import torch;print(torch.utils.cmake_prefix_path)'), which is
#                    CUDA-enabled on a GPU machine, so the networks run on CUDA too
#   CUDA_ARCHS       CMAKE_CUDA_ARCHITECTURES; 90 (H100, H200)
#   JOBS             parallel compile and test jobs; all cores
#   TARGETS          space-separated build targets; empty = all
#   CTEST_ARGS       extra ctest arguments (e.g. "-R gpu"); set SKIP_TESTS=1 to build only
#   ARAPD_GPU_VULKAN 1 (default) builds the Vulkan backend from the carried loader, headers and
#                    glslangValidator when they are there (it switches itself off, saying why,
#                    when not); 0 switches it off
# Assimp (MD2 import) is switched off: the GPU image has none.
set -euo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
deps="${ARAPD_DEPS_DIR:-/tmp/arapd-deps}"
build="${ARAPD_GPU_BUILD:-$root/build-gpu}"
archs="${CUDA_ARCHS:-90}"
jobs="${JOBS:-$(nproc)}"
log() { echo "gpu-build: $*"; }

# 1. The carried Debian packages, unpacked outside /.
shopt -s nullglob
debs=("$root"/.gpudeps/*.deb)
if [[ ${#debs[@]} -eq 0 ]]; then
  log "no .deb files in $root/.gpudeps (run scripts/gpu-prepare.sh here and carry .gpudeps)" >&2
  exit 1
fi
mkdir -p "$deps"
for deb in "${debs[@]}"; do
  if command -v dpkg >/dev/null 2>&1; then
    dpkg -x "$deb" "$deps"
  else  # a .deb is an ar archive holding data.tar.*
    tmp=$(mktemp -d)
    (cd "$tmp" && ar x "$deb" && tar -xf data.tar.* -C "$deps")
    rm -rf "$tmp"
  fi
done
log "unpacked ${#debs[@]} packages into $deps"
# The human family's motion-capture clips sit at a fixed path (geometry/body/body_family.h): copy the
# carried ones there when the machine has none (a new folder of data files; nothing else in /
# is touched).
bvh=/usr/share/assimp/models/BVH
if [[ ! -e "$bvh" && -d "$root/.gpudeps/assimp-models/BVH" ]]; then
  mkdir -p "$(dirname "$bvh")"
  cp -r "$root/.gpudeps/assimp-models/BVH" "$bvh"
  log "copied the carried BVH clips to $bvh"
fi
multiarch=x86_64-linux-gnu
export LD_LIBRARY_PATH="$deps/usr/lib/$multiarch${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"

# 2. LibTorch and CUDA.
if [[ -z "${TORCH_PREFIX:-}" ]]; then
  TORCH_PREFIX=$(python3 -c 'import torch;print(torch.utils.cmake_prefix_path)')
fi
nvcc_path=$(command -v nvcc || true)
[[ -z "$nvcc_path" && -x /usr/local/cuda/bin/nvcc ]] && nvcc_path=/usr/local/cuda/bin/nvcc
if [[ -z "$nvcc_path" ]]; then
  log "nvcc not found (PATH, /usr/local/cuda/bin)" >&2
  exit 1
fi
cuda_root=$(cd "$(dirname "$nvcc_path")/.." && pwd)
log "torch: $TORCH_PREFIX; nvcc: $nvcc_path; CUDA architectures: $archs"

# Vulkan from the carried packages: explicit paths, so no multiarch search rules matter; the
# NVIDIA ICD where the device tool's machines keep it, unless the caller named one.
vulkan=(-DARAPD_WITH_VULKAN=OFF)
if [[ "${ARAPD_GPU_VULKAN:-1}" == 1 && -x "$deps/usr/bin/glslangValidator" ]]; then
  vulkan=(-DARAPD_WITH_VULKAN=ON
    -DVulkan_INCLUDE_DIR="$deps/usr/include"
    -DVulkan_LIBRARY="$deps/usr/lib/$multiarch/libvulkan.so"
    -DARAPD_GLSLANG_VALIDATOR="$deps/usr/bin/glslangValidator")
  icd=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
  if [[ -z "${VK_DRIVER_FILES:-}" && -f "$icd" ]]; then
    export VK_DRIVER_FILES="$icd"
  fi
  log "vulkan: from $deps (ICD: ${VK_DRIVER_FILES:-loader default})"
fi

# 3. Configure. The unpacked prefix comes first, so its packages win over anything on the
# machine; lemonConfig.cmake hard-codes /usr paths, hence its two cache entries.
generator=()
command -v ninja >/dev/null 2>&1 && generator=(-G Ninja)
cmake -S "$root" -B "$build" "${generator[@]}" \
  -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$deps/usr;$TORCH_PREFIX" \
  -DLEMON_INCLUDE_DIR="$deps/usr/include" \
  -DLEMON_LIBRARY="$deps/usr/lib/$multiarch/liblemon.a" \
  "${vulkan[@]}" \
  -DARAPD_WITH_ASSIMP=OFF \
  -DARAPD_WITH_CUDA=ON \
  -DCMAKE_CUDA_COMPILER="$nvcc_path" \
  -DCUDAToolkit_ROOT="$cuda_root" \
  -DCMAKE_CUDA_ARCHITECTURES="$archs"

# 4. Build.
read -r -a targets <<<"${TARGETS:-}"
if [[ ${#targets[@]} -gt 0 ]]; then
  cmake --build "$build" -j "$jobs" --target "${targets[@]}"
else
  cmake --build "$build" -j "$jobs"
fi
log "built in $build"

# 5. Test: the same CTest suite as CI, with the CUDA tests running instead of skipping.
if [[ "${SKIP_TESTS:-0}" != 1 ]]; then
  read -r -a extra <<<"${CTEST_ARGS:-}"
  (cd "$build" && ctest --output-on-failure -j "$jobs" "${extra[@]}")
  log "tests passed"
fi
