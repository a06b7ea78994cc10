# Tests of arapd-report (apps.report_*), included from tests/CMakeLists.txt after tests/apps/ (it
# uses that folder's tiny runs: fixtures train_run, train_all, eval_json). The reports are made
# from the alternating run (curves of all three stages) compared with the Stage I run, with
# samples of every mode; then headless Chromium loads them (report_browser_check.py: console
# errors, background-only canvas, missing gallery items), keeping a screenshot in
# build/tests/report-work/. The browser tests skip (exit 77) where Chromium is not installed.
set(report_work "${CMAKE_CURRENT_BINARY_DIR}/report-work")
set(report_runs "${CMAKE_CURRENT_BINARY_DIR}/apps/data-work")
set(report_check "${PROJECT_SOURCE_DIR}/tests/apps/run_data_check.cmake")
file(MAKE_DIRECTORY "${report_work}")

# arapd_report_test(<name> PROGRAM <target> ARGS ... [EXPECT code] [REGEX re] [ABSENT path]
#                   [SETUP fixture] [REQUIRES fixtures...] [SKIP_REGEX re])
function(arapd_report_test name)
  cmake_parse_arguments(T "" "PROGRAM;EXPECT;REGEX;ABSENT;SETUP;SKIP_REGEX" "ARGS;REQUIRES" ${ARGN})
  set(defs "-DEXE=$<TARGET_FILE:${T_PROGRAM}>")
  foreach(var EXPECT REGEX ABSENT)
    if(DEFINED T_${var})
      list(APPEND defs "-D${var}=${T_${var}}")
    endif()
  endforeach()
  add_test(NAME apps.report_${name}
           COMMAND ${CMAKE_COMMAND} ${defs} -P "${report_check}" -- ${T_ARGS})
  set_tests_properties(apps.report_${name} PROPERTIES TIMEOUT 300)
  if(DEFINED T_SETUP)
    set_tests_properties(apps.report_${name} PROPERTIES FIXTURES_SETUP ${T_SETUP})
  endif()
  if(DEFINED T_REQUIRES)
    set_tests_properties(apps.report_${name} PROPERTIES FIXTURES_REQUIRED "${T_REQUIRES}")
  endif()
  if(DEFINED T_SKIP_REGEX)
    set_tests_properties(apps.report_${name} PROPERTIES SKIP_REGULAR_EXPRESSION "${T_SKIP_REGEX}")
  endif()
endfunction()

set(run "${report_runs}/train-all")
# ---- inputs: one sample folder of each mode from the alternating run ----
arapd_report_test(sample_random PROGRAM arapd-sample SETUP report_samples REQUIRES train_all
                  ARGS --run "${run}" --n 3 --seed 4 --out "${report_work}/samples" --overwrite
                  REGEX "wrote 3 random shapes")
arapd_report_test(sample_interpolate PROGRAM arapd-sample SETUP report_samples REQUIRES train_all
                  ARGS --run "${run}" --interpolate 0 5 --steps 4 --out "${report_work}/interp"
                       --overwrite
                  REGEX "wrote 4 interpolated shapes")
arapd_report_test(sample_reconstruct PROGRAM arapd-sample SETUP report_samples REQUIRES train_all
                  ARGS --run "${run}" --reconstruct 1 --out "${report_work}/recon" --overwrite
                  REGEX "mean vertex error")

# ---- reports ----
arapd_report_test(help PROGRAM arapd-report ARGS --help
                  REGEX "--run.*--out.*--samples.*--eval.*--compare.*--png")
arapd_report_test(full PROGRAM arapd-report SETUP report_full
                  REQUIRES report_samples eval_json train_run
                  ARGS --run "${run}" --compare "${report_runs}/train-run"
                       --samples "${report_work}/samples" "${report_work}/interp"
                       "${report_work}/recon" --eval "${report_runs}/eval.json"
                       --out "${report_work}/full" --overwrite
                  REGEX "wrote .*full/index\\.html \\(3 galleries, 14 shapes, .* 1 eval files, 0 sections missing\\)")
# A run alone: every other section is marked missing, with the command that makes it.
arapd_report_test(bare PROGRAM arapd-report SETUP report_bare REQUIRES train_run
                  ARGS --run "${report_runs}/train-run" --out "${report_work}/bare" --overwrite
                  REGEX "wrote .*bare/index\\.html \\(0 galleries, 0 shapes, .* 4 sections missing\\)")
# A run killed while writing log.jsonl: the truncated last line is skipped and named.
add_test(NAME apps.report_truncate_log
         COMMAND ${CMAKE_COMMAND} "-DFROM=${report_runs}/train-run" "-DTO=${report_work}/truncated-run"
                 -P "${PROJECT_SOURCE_DIR}/tests/apps/report_truncate_log.cmake")
set_tests_properties(apps.report_truncate_log PROPERTIES FIXTURES_REQUIRED train_run
                     FIXTURES_SETUP report_truncated_run)
arapd_report_test(truncated_log PROGRAM arapd-report SETUP report_truncated
                  REQUIRES report_truncated_run
                  ARGS --run "${report_work}/truncated-run" --out "${report_work}/truncated"
                       --overwrite
                  REGEX "wrote .*truncated-run: log\\.jsonl line [0-9]+ \\(the last, no newline: truncated\\?\\)")
# Bad input: exit 2, the folder named, no output (nor temporary folder) left.
arapd_report_test(missing_run PROGRAM arapd-report
                  ARGS --run "${report_work}/nowhere" --out "${report_work}/bad"
                  EXPECT 2 REGEX "--run '.*nowhere' does not exist" ABSENT "${report_work}/bad")
arapd_report_test(not_a_run PROGRAM arapd-report REQUIRES report_samples
                  ARGS --run "${report_work}/samples" --out "${report_work}/bad"
                  EXPECT 2 REGEX "samples' is not a run folder" ABSENT "${report_work}/bad")
arapd_report_test(bad_samples PROGRAM arapd-report REQUIRES train_run
                  ARGS --run "${report_runs}/train-run" --samples "${report_runs}/train-run"
                       --out "${report_work}/bad"
                  EXPECT 2 REGEX "train-run' has no summary\\.json" ABSENT "${report_work}/bad")
arapd_report_test(bad_eval PROGRAM arapd-report REQUIRES train_run
                  ARGS --run "${report_runs}/train-run" --eval "${report_runs}/train-run/run.json"
                       --out "${report_work}/bad"
                  EXPECT 2 REGEX "run\\.json' has no \"runs\" array" ABSENT "${report_work}/bad")

# ---- in a real browser (skipped without Chromium) ----
find_package(Python3 COMPONENTS Interpreter QUIET)
if(Python3_Interpreter_FOUND)
  set(browser_check "${Python3_EXECUTABLE}" "${PROJECT_SOURCE_DIR}/tests/apps/report_browser_check.py")
  add_test(NAME apps.report_browser_full
           COMMAND ${browser_check} "${report_work}/full" --serve
                   --screenshot "${report_work}/full-screenshot.png"
                   --expect random:3 --expect interpolate:6 --expect reconstruct:1 --min-charts 6)
  set_tests_properties(apps.report_browser_full PROPERTIES FIXTURES_REQUIRED report_full
                       SKIP_RETURN_CODE 77 TIMEOUT 120)
  add_test(NAME apps.report_browser_bare
           COMMAND ${browser_check} "${report_work}/bare"
                   --screenshot "${report_work}/bare-screenshot.png"
                   --expect-missing random interpolate reconstruct eval --min-charts 2)
  set_tests_properties(apps.report_browser_bare PROPERTIES FIXTURES_REQUIRED report_bare
                       SKIP_RETURN_CODE 77 TIMEOUT 120)
  add_test(NAME apps.report_browser_truncated
           COMMAND ${browser_check} "${report_work}/truncated"
                   --expect-missing random interpolate reconstruct eval --min-charts 2)
  set_tests_properties(apps.report_browser_truncated PROPERTIES FIXTURES_REQUIRED report_truncated
                       SKIP_RETURN_CODE 77 TIMEOUT 120)
endif()
# --png: renders of every gallery item, the contact sheet and the curves, by headless Chromium.
arapd_report_test(png PROGRAM arapd-report REQUIRES report_samples train_run
                  ARGS --run "${run}" --samples "${report_work}/samples" "${report_work}/recon"
                       --out "${report_work}/png" --overwrite --png --png-size 128
                  REGEX "wrote .*png/index\\.html .*; [1-9][0-9]* PNG files in png/\\)"
                  SKIP_REGEX "needs headless Chromium and none was found")
# arapd-sample --report: the samples, then arapd-report on them into OUT/report.
arapd_report_test(sample_flag PROGRAM arapd-sample REQUIRES train_all
                  ARGS --run "${run}" --n 2 --seed 5 --out "${report_work}/sampled" --overwrite
                       --report
                  REGEX "wrote 2 random shapes.*wrote .*sampled/report/index\\.html \\(1 galleries, 4 shapes")
