# libFuzzer targets of the parsers (issue 22; scripts/fuzz.sh TARGET SECONDS builds and runs one).
# Configured only with -DARAPD_FUZZ=ON and clang; scripts/fuzz.sh sets the sanitizer flags
# (address, undefined, and fuzzer-no-link for geometry/ so its code is coverage-instrumented).
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "ARAPD_FUZZ needs clang (libFuzzer): use scripts/fuzz.sh")
endif()
set(ARAPD_FUZZ_TARGETS read_mesh read_point_set npy bvh md2 config collection_json)
foreach(name IN LISTS ARAPD_FUZZ_TARGETS)
  add_executable(fuzz_${name} fuzz_${name}.cpp)
  arapd_target_defaults(fuzz_${name})
  target_include_directories(fuzz_${name} PRIVATE "${PROJECT_SOURCE_DIR}")
  target_link_libraries(fuzz_${name} PRIVATE arapd::geometry)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
endforeach()
# The config reader lives in learn/ but needs only toml++ and geometry/ headers.
target_sources(fuzz_config PRIVATE "${PROJECT_SOURCE_DIR}/learn/common/config.cpp")
target_link_libraries(fuzz_config PRIVATE tomlplusplus::tomlplusplus)
