#!/usr/bin/env python3
"""Runs tests/gpu/cuda/cuda_backend_test.cpp against the CUDA kernels compiled for the CPU.

A logic check of gpu/cuda/*.cu for machines without an NVIDIA GPU (issue 7): the kernel sources
are compiled by the host compiler with emu.h standing in for the CUDA built-ins (threadIdx,
__syncthreads, atomics, __ldg, ...; kernels with barriers run one fiber per CUDA thread, the
others thread after thread), cub::DeviceScan is a sequential scan, and runtime.cpp is a stand-in CUDA
runtime with host memory as device memory. The host side (gpu/cuda/*.cpp) and the test are compiled as they
are. What it cannot find: races and missing barriers (threads of a block never overlap between
barriers), warp-level effects, and the device's float rounding (FMA contraction); only a GPU run
(scripts/gpu-check.sh) settles those.

usage: scripts/cuda-emulation/run.py BUILD_DIR [gtest args]
BUILD_DIR: a configured and built tree (libarapd_geometry.a and the test's link line are reused).
"""
import pathlib
import re
import shlex
import subprocess
import sys

here = pathlib.Path(__file__).resolve().parent
root = here.parent.parent
build = pathlib.Path(sys.argv[1]).resolve()
work = build / "cuda-emulation"
work.mkdir(exist_ok=True)
cuda_include = "/usr/local/cuda/include"

flags_make = (build / "tests/CMakeFiles/gpu_cuda_backend_test.dir/flags.make").read_text()
includes = re.search(r"^CXX_INCLUDES = (.*)$", flags_make, re.M).group(1)
base = ["g++", "-std=c++17", "-O2", "-fopenmp", "-Wno-unknown-pragmas", "-DARAPD_WITH_CUDA=1",
        "-DGTEST_HAS_PTHREAD=1", f"-I{root}", f"-I{root}/tests", "-isystem", cuda_include]
base += shlex.split(includes)


def compile(src, obj, extra=()):
    cmd = base + list(extra) + ["-c", str(src), "-o", str(obj)]
    subprocess.run(cmd, check=True)
    return str(obj)


objects = []
# Kernels: triple-chevron launches become emu_launch calls; CUB's header is replaced by emu.h's.
for name in ["check", "percentile", "fit_rotations", "marching_cubes", "chamfer_hausdorff"]:
    s = (root / "gpu/cuda" / f"{name}.cu").read_text()
    s = s.replace("#include <cub/device/device_scan.cuh>", "")

    def launch(m):
        fn = "emu_launch_sync" if m.group(1) in ("percentile_kernel", "partial_kernel") else "emu_launch"
        return f"{fn}({m.group(1)}, {m.group(2)}, "

    s = re.sub(r"(\w+)<<<(.*?), 0, stream>>>\(", launch, s, flags=re.S)
    src = work / f"{name}.cpp"
    src.write_text(f'#include "{here}/emu.h"\n' + s)
    objects.append(compile(src, work / f"{name}.o", ["-ffp-contract=off"]))
for src in ["gpu/cuda/cuda_context.cpp", "gpu/cuda/cuda_backend.cpp",
            "gpu/cuda/percentile_host.cpp", "gpu/cuda/fit_rotations_host.cpp",
            "gpu/cuda/marching_cubes_host.cpp", "gpu/cuda/chamfer_host.cpp",
            "gpu/argument_checks.cpp", "gpu/backend.cpp", "gpu/make_backend.cpp",
            "gpu/list_cuda_devices.cpp", "gpu/list_vulkan_devices.cpp", "gpu/cpu/cpu_backend.cpp",
            "tests/gpu/cuda/cuda_backend_test.cpp"]:
    objects.append(compile(root / src, work / (pathlib.Path(src).stem + ".o")))
objects.append(compile(here / "runtime.cpp", work / "runtime.o"))

# The test's own link line, minus the CUDA runtime, Vulkan and arapd_gpu (replaced above).
link = (build / "tests/CMakeFiles/gpu_cuda_backend_test.dir/link.txt").read_text().split()
libs = link[link.index("gpu_cuda_backend_test") + 1:]
drop = ("libarapd_gpu.a", "libarapd_cuda_kernels.a", "cudart", "cudadevrt", "libvulkan", "-L/usr/local/cuda")
libs = [t for t in libs if not any(d in t for d in drop)]
exe = work / "cuda_backend_test_emulated"
subprocess.run(["g++", "-o", str(exe)] + objects + libs + ["-fopenmp", "-lpthread"], check=True,
               cwd=build / "tests")
gtest = sys.argv[2:]
sys.exit(subprocess.run([str(exe)] + gtest).returncode)
