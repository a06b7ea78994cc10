# One GoogleTest executable per test file, mirroring the source tree (tests/geometry/ROOM/X_test.cpp
# tests geometry/ROOM/X). Discovered by CTest, so `ctest -R name` runs one case.
function(arapd_add_tests layer library)
  file(GLOB_RECURSE test_sources CONFIGURE_DEPENDS
       "${CMAKE_CURRENT_SOURCE_DIR}/${layer}/*_test.cpp")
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
# Every SIMD path on every machine (issue 17): the dispatched kernels' tests again with the
# dispatch capped by ARAPD_ISA (geometry/core/simd_level.h), so an AVX-512 CPU runs the AVX2 and
# baseline paths against the double references too. learn's fused kernels follow below.
foreach(isa generic avx2)
  foreach(suite chamfer_hausdorff svd3x3 fit_rotations r_deform)
    add_test(NAME geometry.isa_${isa}.${suite} COMMAND geometry_${suite}_test)
    set_tests_properties(geometry.isa_${isa}.${suite} PROPERTIES ENVIRONMENT ARAPD_ISA=${isa}
                         TIMEOUT 600)
  endforeach()
endforeach()
if(TARGET arapd_gpu)
  arapd_add_tests(gpu arapd::gpu)
  # The cuda backend's device-pointer tests allocate device memory themselves.
  if(ARAPD_CUDA_ENABLED)
    target_link_libraries(gpu_cuda_backend_test PRIVATE CUDA::cudart_static)
    target_compile_definitions(gpu_cuda_backend_test PRIVATE ARAPD_WITH_CUDA=1)
    # The same tests against the CUDA kernels compiled for the CPU (scripts/cuda-emulation): a
    # logic check of gpu/cuda/*.cu where no NVIDIA GPU is (CI). About a minute on 2 cores.
    find_package(Python3 COMPONENTS Interpreter QUIET)
    if(Python3_Interpreter_FOUND)
      add_test(NAME gpu.cuda_emulation
               COMMAND "${Python3_EXECUTABLE}" "${PROJECT_SOURCE_DIR}/scripts/cuda-emulation/run.py"
                       "${CMAKE_BINARY_DIR}")
      set_tests_properties(gpu.cuda_emulation PROPERTIES TIMEOUT 900)
    endif()
  endif()
endif()

# learn/: one executable for all its tests, so LibTorch's headers are precompiled and its
# libraries linked once (a test file per unit all the same).
file(GLOB_RECURSE learn_test_sources CONFIGURE_DEPENDS
     "${CMAKE_CURRENT_SOURCE_DIR}/learn/*_test.cpp")
add_executable(learn_tests ${learn_test_sources})
arapd_target_defaults(learn_tests)
target_link_libraries(learn_tests PRIVATE arapd::learn GTest::gtest GTest::gtest_main
                                          OpenMP::OpenMP_CXX nlohmann_json::nlohmann_json)
target_include_directories(learn_tests PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}")
target_compile_definitions(learn_tests PRIVATE ARAPD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_precompile_headers(learn_tests PRIVATE <torch/torch.h> <gtest/gtest.h>)
foreach(isa generic avx2)
  add_test(NAME learn.isa_${isa}.fused_kernels
           COMMAND learn_tests --gtest_filter=ChebConvFused.*:MeshPool.*:*MeshAutoencoder*)
  set_tests_properties(learn.isa_${isa}.fused_kernels PROPERTIES ENVIRONMENT ARAPD_ISA=${isa}
                       TIMEOUT 600)
endforeach()
gtest_discover_tests(learn_tests TEST_PREFIX "learn." DISCOVERY_TIMEOUT 120
                     PROPERTIES TIMEOUT 600)

# Smoke tests of the programs: they run end to end and write what they promise.
if(ARAPD_BUILD_APPS)
  add_test(NAME apps.demo_runs
           COMMAND arapd-demo --out "${CMAKE_CURRENT_BINARY_DIR}/demo-smoke" --frequency 6)
  add_test(NAME apps.demo_wrote_summary
           COMMAND ${CMAKE_COMMAND} -E cat "${CMAKE_CURRENT_BINARY_DIR}/demo-smoke/summary.json")
  set_tests_properties(apps.demo_wrote_summary PROPERTIES DEPENDS apps.demo_runs
                       PASS_REGULAR_EXPRESSION "\"limb_is_genus0\": true")
  add_test(NAME apps.bench_rejects_unknown_backend COMMAND arapd-bench --gpu-backend nosuch)
  set_tests_properties(apps.bench_rejects_unknown_backend PROPERTIES WILL_FAIL TRUE)
  # Every backend in one run prints the ratio table; skipped where no Vulkan exists at all.
  add_test(NAME apps.bench_vulkan_ratio_table
           COMMAND arapd-bench --gpu-backend cpu,vulkan --quick --only percentile)
  set_tests_properties(apps.bench_vulkan_ratio_table PROPERTIES
                       PASS_REGULAR_EXPRESSION "percentile +vulkan .*[0-9]x"
                       SKIP_REGULAR_EXPRESSION "no usable Vulkan device;has no Vulkan;loader supports only")
  # --validate checks every row against the kernel tolerances, on every backend there is.
  add_test(NAME apps.bench_validate
           COMMAND arapd-bench --gpu-backend cpu,vulkan --quick --only percentile,rotations --validate)
  set_tests_properties(apps.bench_validate PROPERTIES
                       PASS_REGULAR_EXPRESSION "validate: [1-9][0-9]* rows within tolerance"
                       SKIP_REGULAR_EXPRESSION "no usable Vulkan device;has no Vulkan;loader supports only")
  # The cuda rows, validated; skipped where the build has no CUDA or no NVIDIA GPU is there.
  add_test(NAME apps.bench_cuda_validate
           COMMAND arapd-bench --gpu-backend cpu,cuda --quick --validate
                   --only percentile,rotations,marching_cubes,distances)
  set_tests_properties(apps.bench_cuda_validate PROPERTIES
                       PASS_REGULAR_EXPRESSION "validate: [1-9][0-9]* rows within tolerance"
                       SKIP_REGULAR_EXPRESSION "no usable CUDA device")
  add_test(NAME apps.bench_quick_json
           COMMAND arapd-bench --quick --only marching_cubes
                   --json "${CMAKE_CURRENT_BINARY_DIR}/bench-smoke.json")
  set_tests_properties(apps.bench_quick_json PROPERTIES PASS_REGULAR_EXPRESSION "wrote [1-9][0-9]* rows")
  add_subdirectory(apps)
  # arapd-report: its reports of the tiny runs above, loaded in headless Chromium.
  include("${CMAKE_CURRENT_SOURCE_DIR}/apps/report.cmake")
endif()
