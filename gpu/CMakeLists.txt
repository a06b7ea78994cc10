# arapd_gpu: the kernel backend interface and its implementations (DESIGN.md section 3). The cpu
# backend forwards to arapd_geometry; the Vulkan backend (vk::raii over SPIR-V embedded from
# shaders/) is built when ARAPD_WITH_VULKAN is ON, the CUDA backend (gpu/cuda/*.cu kernels over the
# static CUDA runtime) when cmake/arapd_cuda.cmake enables CUDA. No Torch, nothing about networks.
add_library(arapd_gpu STATIC argument_checks.cpp backend.cpp cpu/cpu_backend.cpp
                             list_cuda_devices.cpp list_vulkan_devices.cpp make_backend.cpp
                             point_grid.cpp r_deform.cpp)
add_library(arapd::gpu ALIAS arapd_gpu)
arapd_target_defaults(arapd_gpu)
target_include_directories(arapd_gpu PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(arapd_gpu PUBLIC arapd::geometry)

if(ARAPD_WITH_VULKAN)
  target_sources(arapd_gpu PRIVATE vulkan/vulkan_context.cpp vulkan/vulkan_buffer.cpp
                                   vulkan/vulkan_pipeline.cpp vulkan/op_support.cpp
                                   vulkan/percentile_op.cpp vulkan/chamfer_op.cpp
                                   vulkan/fit_rotations_op.cpp vulkan/scan_op.cpp
                                   vulkan/marching_cubes_op.cpp vulkan/vulkan_backend.cpp)
  # PUBLIC so tests can reach VulkanBackend (gpu/vulkan/vulkan_backend.h) only in builds that have it.
  target_compile_definitions(arapd_gpu PUBLIC ARAPD_WITH_VULKAN=1)
  target_link_libraries(arapd_gpu PRIVATE Vulkan::Vulkan)
  arapd_add_shaders(arapd_gpu "${PROJECT_SOURCE_DIR}/shaders/percentile.comp"
                              "${PROJECT_SOURCE_DIR}/shaders/percentile_fallback.comp"
                              "${PROJECT_SOURCE_DIR}/shaders/chamfer_hausdorff.comp"
                              "${PROJECT_SOURCE_DIR}/shaders/chamfer_grid.comp"
                              "${PROJECT_SOURCE_DIR}/shaders/fit_rotations.comp"
                              "${PROJECT_SOURCE_DIR}/shaders/marching_cubes.comp"
                              "${PROJECT_SOURCE_DIR}/shaders/marching_cubes_signs.comp"
                              "${PROJECT_SOURCE_DIR}/shaders/scan.comp")
endif()

if(ARAPD_CUDA_ENABLED)
  # The kernels in their own library: raw pointers only (no Eigen or OpenMesh in device code),
  # compiled by nvcc with its own warning flags; no separable compilation (no device calls across
  # files), so no device link step.
  add_library(arapd_cuda_kernels STATIC cuda/check.cu cuda/percentile.cu cuda/fit_rotations.cu
                                        cuda/marching_cubes.cu cuda/chamfer_hausdorff.cu)
  target_compile_features(arapd_cuda_kernels PUBLIC cxx_std_17 cuda_std_17)
  set_target_properties(arapd_cuda_kernels PROPERTIES POSITION_INDEPENDENT_CODE ON
                                                      CUDA_EXTENSIONS OFF)
  target_include_directories(arapd_cuda_kernels PUBLIC "${PROJECT_SOURCE_DIR}")
  target_compile_options(arapd_cuda_kernels PRIVATE
                         $<$<COMPILE_LANGUAGE:CUDA>:-Xcompiler=-Wall,-Wextra>)
  target_link_libraries(arapd_cuda_kernels PUBLIC CUDA::cudart_static)

  target_sources(arapd_gpu PRIVATE cuda/cuda_context.cpp cuda/cuda_backend.cpp
                                   cuda/percentile_host.cpp cuda/fit_rotations_host.cpp
                                   cuda/marching_cubes_host.cpp cuda/chamfer_host.cpp)
  # PRIVATE: only make_backend.cpp and list_cuda_devices.cpp ask; the CUDA test target sets it for itself (tests/CMakeLists.txt).
  # A PUBLIC define would change the flags of everything above arapd_gpu (learn/, apps/), so the
  # first CUDA build of a folder would miss ccache on all of it (20+ minutes here).
  target_compile_definitions(arapd_gpu PRIVATE ARAPD_WITH_CUDA=1)
  target_link_libraries(arapd_gpu PRIVATE arapd_cuda_kernels CUDA::cudart_static)
endif()
