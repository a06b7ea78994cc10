# CUDA (issue 7) for the cuda backend of arapd_gpu: CUDA C++ kernels (gpu/cuda/*.cu) and the host
# side (gpu/cuda/cuda_backend.cpp) over the static CUDA runtime.
#
# ARAPD_WITH_CUDA is AUTO by default: ON where nvcc is found (on the PATH, through CUDACXX or
# CMAKE_CUDA_COMPILER, or in $CUDA_HOME/bin, $CUDA_PATH/bin, /usr/local/cuda/bin), else OFF,
# saying why. Force it with -DARAPD_WITH_CUDA=ON (fails when nvcc is missing) or OFF. Compiling
# needs no GPU and no driver: CI compiles the kernels on a machine that cannot run them, and
# make_backend(BackendKind::kCuda) then reports that no usable CUDA device exists.
#
# CMAKE_CUDA_ARCHITECTURES defaults to "80;90": sm_80 (A100) and sm_90 (H100/H200) machine code,
# plus compute_90 PTX that newer GPUs JIT-compile. Each architecture adds a full device
# compilation of every .cu file, so the list is kept to the two we run on; scripts/gpu-build.sh
# passes 90 alone. Override with -DCMAKE_CUDA_ARCHITECTURES=...
#
# Whether the networks (learn/) run on CUDA does not depend on this option: it depends on the
# LibTorch that arapd_torch.cmake finds (the CUDA one inside the PyTorch package on a GPU machine).
set(ARAPD_WITH_CUDA AUTO CACHE STRING "Build the CUDA backend of arapd_gpu: AUTO, ON or OFF")
set_property(CACHE ARAPD_WITH_CUDA PROPERTY STRINGS AUTO ON OFF)

string(TOUPPER "${ARAPD_WITH_CUDA}" _arapd_cuda_wanted)
if(NOT _arapd_cuda_wanted STREQUAL "AUTO")
  if(ARAPD_WITH_CUDA)
    set(_arapd_cuda_wanted ON)
  else()
    set(_arapd_cuda_wanted OFF)
  endif()
endif()
set(ARAPD_CUDA_ENABLED OFF)
if(NOT _arapd_cuda_wanted STREQUAL "OFF")
  # check_language looks only at CUDACXX, CMAKE_CUDA_COMPILER and the PATH; the toolkit's usual
  # homes are tried too, so a bare `cmake -S . -B build` finds /usr/local/cuda/bin/nvcc.
  if(NOT CMAKE_CUDA_COMPILER AND NOT DEFINED ENV{CUDACXX})
    find_program(ARAPD_NVCC nvcc HINTS ENV CUDA_HOME ENV CUDA_PATH PATH_SUFFIXES bin
                 PATHS /usr/local/cuda/bin)
    if(ARAPD_NVCC)
      set(CMAKE_CUDA_COMPILER "${ARAPD_NVCC}" CACHE FILEPATH "CUDA compiler")
    endif()
  endif()
  include(CheckLanguage)
  check_language(CUDA)
  if(CMAKE_CUDA_COMPILER)
    set(ARAPD_CUDA_ENABLED ON)
  elseif(_arapd_cuda_wanted STREQUAL "ON")
    message(FATAL_ERROR "arapd: ARAPD_WITH_CUDA=ON but no working nvcc was found (set CUDACXX "
                        "or CMAKE_CUDA_COMPILER, or put nvcc on the PATH)")
  else()
    message(STATUS "arapd: CUDA backend OFF, not found: nvcc (CUDA toolkit)")
  endif()
else()
  message(STATUS "arapd: CUDA backend OFF (ARAPD_WITH_CUDA=OFF)")
endif()

if(ARAPD_CUDA_ENABLED)
  if(NOT DEFINED CMAKE_CUDA_ARCHITECTURES)
    set(CMAKE_CUDA_ARCHITECTURES "80;90" CACHE STRING "CUDA architectures (sm_XX) to build for")
  endif()
  if(ARAPD_USE_CCACHE AND ARAPD_CCACHE)
    set(CMAKE_CUDA_COMPILER_LAUNCHER "${ARAPD_CCACHE}")
  endif()
  enable_language(CUDA)
  find_package(CUDAToolkit REQUIRED)
  message(STATUS "arapd: CUDA backend ON (nvcc ${CMAKE_CUDA_COMPILER_VERSION}, "
                 "architectures ${CMAKE_CUDA_ARCHITECTURES})")
endif()
unset(_arapd_cuda_wanted)
