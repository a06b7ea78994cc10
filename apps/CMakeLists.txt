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

# arapd-complete: completions of partial scans by a run's conditional model.
add_executable(arapd-complete arapd-complete/main.cpp)
arapd_target_defaults(arapd-complete)
target_link_libraries(arapd-complete PRIVATE arapd::learn CLI11::CLI11 nlohmann_json::nlohmann_json)

# arapd-eval: the paper's Table 1 metrics of trained runs (learn/evaluation/evaluate.h).
add_executable(arapd-eval arapd-eval/main.cpp)
arapd_target_defaults(arapd-eval)
target_link_libraries(arapd-eval PRIVATE arapd::learn CLI11::CLI11)

# arapd-report: an offline HTML report of a run (docs/report.md). Links arapd::geometry only: it
# reads the files the other programs write. The page templates (arapd-report/web/) are embedded
# at build time; three.js and Chart.js are copied from Debian's libjs-three / libjs-chart.js when
# a report is written.
set(ARAPD_REPORT_WEB
    "${CMAKE_CURRENT_SOURCE_DIR}/arapd-report/web/index.html"
    "${CMAKE_CURRENT_SOURCE_DIR}/arapd-report/web/report.css"
    "${CMAKE_CURRENT_SOURCE_DIR}/arapd-report/web/report.js")
set(ARAPD_REPORT_ASSETS "${CMAKE_CURRENT_BINARY_DIR}/arapd-report-web/web_assets.cpp")
add_custom_command(
  OUTPUT "${ARAPD_REPORT_ASSETS}"
  COMMAND ${CMAKE_COMMAND} "-DOUT=${ARAPD_REPORT_ASSETS}" "-DFILES=${ARAPD_REPORT_WEB}"
          -P "${CMAKE_CURRENT_SOURCE_DIR}/arapd-report/embed_web_assets.cmake"
  DEPENDS ${ARAPD_REPORT_WEB} "${CMAKE_CURRENT_SOURCE_DIR}/arapd-report/embed_web_assets.cmake"
  COMMENT "Embedding the arapd-report page templates"
  VERBATIM)
file(GLOB ARAPD_REPORT_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/arapd-report/*.cpp")
add_executable(arapd-report ${ARAPD_REPORT_SOURCES} "${ARAPD_REPORT_ASSETS}")
arapd_target_defaults(arapd-report)
target_link_libraries(arapd-report PRIVATE arapd::geometry CLI11::CLI11
                                           nlohmann_json::nlohmann_json)
