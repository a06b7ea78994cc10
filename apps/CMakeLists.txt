# Thin command-line programs over the libraries (no algorithms here).
file(GLOB ARAPD_BENCH_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/arapd-bench/*.cpp")
add_executable(arapd-bench ${ARAPD_BENCH_SOURCES})
arapd_target_defaults(arapd-bench)
# arapd::learn for the mesh autoencoder family (bench_mesh_ae.cpp).
target_link_libraries(arapd-bench PRIVATE arapd::geometry arapd::gpu arapd::learn CLI11::CLI11
                                          nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX)

add_executable(arapd-demo arapd-demo/main.cpp)
arapd_target_defaults(arapd-demo)
target_link_libraries(arapd-demo PRIVATE arapd::geometry CLI11::CLI11 OpenMP::OpenMP_CXX)

# arapd-data: make built-in datasets, import collections, validate, summarize and export them.
file(GLOB ARAPD_DATA_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/arapd-data/*.cpp")
add_executable(arapd-data ${ARAPD_DATA_SOURCES})
arapd_target_defaults(arapd-data)
target_link_libraries(arapd-data PRIVATE arapd::geometry CLI11::CLI11 OpenMP::OpenMP_CXX)

# arapd-train / arapd-sample: Stage I training and sampling over arapd::learn.
add_executable(arapd-train arapd-train/main.cpp)
arapd_target_defaults(arapd-train)
target_link_libraries(arapd-train PRIVATE arapd::learn CLI11::CLI11)

add_executable(arapd-sample arapd-sample/main.cpp)
arapd_target_defaults(arapd-sample)
target_link_libraries(arapd-sample PRIVATE arapd::learn CLI11::CLI11)

# arapd-eval: the paper's Table 1 metrics of trained runs (learn/evaluation/evaluate.h).
add_executable(arapd-eval arapd-eval/main.cpp)
arapd_target_defaults(arapd-eval)
target_link_libraries(arapd-eval PRIVATE arapd::learn CLI11::CLI11)
