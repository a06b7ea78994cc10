# arapd_geometry: meshes, point sets and the CPU reference of every kernel. No Torch, no Vulkan.
file(GLOB_RECURSE ARAPD_GEOMETRY_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
add_library(arapd_geometry STATIC ${ARAPD_GEOMETRY_SOURCES})
add_library(arapd::geometry ALIAS arapd_geometry)
arapd_target_defaults(arapd_geometry)
target_include_directories(arapd_geometry PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(arapd_geometry
  PUBLIC Eigen3::Eigen
  PRIVATE OpenMeshCore OpenMeshTools OpenMP::OpenMP_CXX nanoflann::nanoflann arapd::lemon
          nlohmann_json::nlohmann_json)
if(ARAPD_WITH_ASSIMP)
  target_link_libraries(arapd_geometry PRIVATE assimp::assimp)
  # Only import_md2.cpp reads it; a target-wide definition would recompile all of geometry/.
  set_property(SOURCE io/import_md2.cpp APPEND PROPERTY COMPILE_DEFINITIONS ARAPD_WITH_ASSIMP=1)
endif()
# OpenMesh's headers define min/max macros on some platforms and want _USE_MATH_DEFINES.
target_compile_definitions(arapd_geometry PRIVATE _USE_MATH_DEFINES)
# GCC 12 reports false maybe-uninitialized warnings inside OpenMesh's property templates.
target_compile_options(arapd_geometry PRIVATE -Wno-maybe-uninitialized)
