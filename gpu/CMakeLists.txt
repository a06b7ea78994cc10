# arapd_gpu: the kernel backend interface and its implementations (DESIGN.md section 3). The cpu
# backend forwards to arapd_geometry; the Vulkan backend (vk::raii over SPIR-V embedded from
# shaders/) is built when ARAPD_WITH_VULKAN is ON. No Torch, nothing about networks.
add_library(arapd_gpu STATIC backend.cpp cpu_backend.cpp point_grid.cpp r_deform.cpp)
add_library(arapd::gpu ALIAS arapd_gpu)
arapd_target_defaults(arapd_gpu)
target_include_directories(arapd_gpu PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(arapd_gpu PUBLIC arapd::geometry)

if(ARAPD_WITH_VULKAN)
  target_sources(arapd_gpu PRIVATE vulkan_context.cpp vulkan_buffer.cpp vulkan_pipeline.cpp
                                   vulkan_backend.cpp)
  # PUBLIC so tests can reach VulkanBackend (gpu/vulkan_backend.h) only in builds that have it.
  target_compile_definitions(arapd_gpu PUBLIC ARAPD_WITH_VULKAN=1)
  target_link_libraries(arapd_gpu PRIVATE Vulkan::Vulkan)
  arapd_add_shaders(arapd_gpu "${PROJECT_SOURCE_DIR}/shaders/percentile.comp"
                              "${PROJECT_SOURCE_DIR}/shaders/chamfer_hausdorff.comp"
                              "${PROJECT_SOURCE_DIR}/shaders/chamfer_grid.comp"
                              "${PROJECT_SOURCE_DIR}/shaders/fit_rotations.comp"
                              "${PROJECT_SOURCE_DIR}/shaders/marching_cubes.comp"
                              "${PROJECT_SOURCE_DIR}/shaders/marching_cubes_signs.comp"
                              "${PROJECT_SOURCE_DIR}/shaders/scan.comp")
endif()
