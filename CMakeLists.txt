cmake_minimum_required(VERSION 3.25)
project(arapd VERSION 0.1.0 LANGUAGES CXX)

# Layers (DESIGN.md section 3): geometry <- gpu <- learn <- apps. gpu/ holds the backend
# interface, the cpu backend, (when Vulkan and glslangValidator are found) the Vulkan backend and
# (when nvcc is found) the CUDA backend; learn/ the LibTorch networks and training.
option(ARAPD_BUILD_TESTS "Build the GoogleTest suite" ON)
option(ARAPD_BUILD_APPS "Build the command-line programs" ON)
option(ARAPD_USE_CCACHE "Use ccache when it is installed" ON)
# scripts/fuzz.sh: geometry/ and the libFuzzer targets of fuzz/ only, built with clang.
option(ARAPD_FUZZ "Build only geometry/ and the libFuzzer targets (clang)" OFF)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

if(ARAPD_USE_CCACHE)
  find_program(ARAPD_CCACHE ccache)
  if(ARAPD_CCACHE)
    set(CMAKE_CXX_COMPILER_LAUNCHER "${ARAPD_CCACHE}")
  endif()
endif()

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(arapd_compile_options)
include(arapd_eigen)
include(arapd_openmesh)
include(arapd_openmp)
include(arapd_nanoflann)
include(arapd_lemon)
include(arapd_assimp)
include(arapd_json)

add_subdirectory(geometry)
if(ARAPD_FUZZ)
  include(arapd_toml)
  add_subdirectory(fuzz)
  return()
endif()
include(arapd_vulkan)
include(arapd_shaders)
include(arapd_cuda)
add_subdirectory(gpu)

include(arapd_torch)
include(arapd_toml)
add_subdirectory(learn)

if(ARAPD_BUILD_APPS)
  include(arapd_cli11)
  add_subdirectory(apps)
endif()

if(ARAPD_BUILD_TESTS)
  include(arapd_gtest)
  enable_testing()
  add_subdirectory(tests)
endif()
