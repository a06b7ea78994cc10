# One GoogleTest executable per test file, mirroring the source tree (tests/geometry/X_test.cpp
# tests geometry/X). Discovered by CTest, so `ctest -R name` runs one case.
function(arapd_add_tests layer library)
  file(GLOB test_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/${layer}/*_test.cpp")
  foreach(source IN LISTS test_sources)
    get_filename_component(name "${source}" NAME_WE)
    set(target "${layer}_${name}")
    add_executable(${target} "${source}")
    arapd_target_defaults(${target})
    target_link_libraries(${target} PRIVATE ${library} GTest::gtest GTest::gtest_main
                                            OpenMP::OpenMP_CXX ${ARGN})
    target_include_directories(${target} PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}")
    gtest_discover_tests(${target} TEST_PREFIX "${layer}." DISCOVERY_TIMEOUT 60
                         PROPERTIES TIMEOUT 600)
  endforeach()
endfunction()

arapd_add_tests(geometry arapd::geometry)
