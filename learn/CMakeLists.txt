# arapd_learn: LibTorch modules, EDM, Stage I training and checkpoints (DESIGN.md section 3).
# The LibTorch headers are precompiled once for the library; files that do not need them
# (configs, progress, logs) skip the precompiled header.
file(GLOB_RECURSE ARAPD_LEARN_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
add_library(arapd_learn STATIC ${ARAPD_LEARN_SOURCES})
add_library(arapd::learn ALIAS arapd_learn)
arapd_target_defaults(arapd_learn)
target_include_directories(arapd_learn PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(arapd_learn PUBLIC arapd::gpu arapd::geometry torch nlohmann_json::nlohmann_json
                                  PRIVATE tomlplusplus::tomlplusplus)
target_link_libraries(arapd_learn PRIVATE OpenMP::OpenMP_CXX)  # Eigen's parallel sparse products
target_precompile_headers(arapd_learn PRIVATE <torch/torch.h>)
set_source_files_properties(
  "${CMAKE_CURRENT_SOURCE_DIR}/common/config.cpp" "${CMAKE_CURRENT_SOURCE_DIR}/common/progress.cpp"
  "${CMAKE_CURRENT_SOURCE_DIR}/common/json_log.cpp" "${CMAKE_CURRENT_SOURCE_DIR}/common/variant.cpp" "${CMAKE_CURRENT_SOURCE_DIR}/mesh/mesh_hierarchy.cpp"
  PROPERTIES SKIP_PRECOMPILE_HEADERS ON)
