# rectify-report (label report):
#   LogReport.*            the bounded log reader and checked analysis (apps/report/log_report.cpp):
#                          malformed messages counted not fatal, huge data lengths not allocated,
#                          damaged headers resynchronised, truncated tails read up to the cut
#   report.cli             the tool's exit codes and output on logs written by the test (no network)
#   report_on_logged_run   a recorded lockstep run reports exactly the live summary (network namespace)
if(TARGET rectify_report_core)
  rectify_add_gtest(report_log_tests test_log_report.cpp ${PROJECT_SOURCE_DIR}/tests/lcm/alloc_counter.cpp
    LIBS rectify_report_core LABELS report)
  target_compile_definitions(report_log_tests PRIVATE RECTIFY_FUZZ_CORPUS="${PROJECT_SOURCE_DIR}/tests/fuzz/corpus")
endif()
if(TARGET rectify-report AND RECTIFY_VENV)
  add_test(NAME report.cli
    COMMAND ${RECTIFY_VENV}/bin/python ${CMAKE_CURRENT_SOURCE_DIR}/report_cli.py $<TARGET_FILE:rectify-report>
            ${CMAKE_CURRENT_BINARY_DIR}/cli)
  set_tests_properties(report.cli PROPERTIES LABELS report TIMEOUT 180
    ENVIRONMENT "PYTHONPATH=${RECTIFY_LCM_PYTHON_DIR};PYTHONNOUSERSITE=1;PYTHONDONTWRITEBYTECODE=1")
endif()
if(TARGET rectify-report AND TARGET rectify-sim AND TARGET rectify-controller AND RECTIFY_VENV)
  add_test(NAME report_on_logged_run
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/report_on_logged_run.sh ${CMAKE_BINARY_DIR} ${RECTIFY_VENV}
            ${PROJECT_SOURCE_DIR}/tests/mp/short.toml ${CMAKE_CURRENT_BINARY_DIR}/work)
  set_tests_properties(report_on_logged_run PROPERTIES LABELS "mp;report" SKIP_RETURN_CODE 77 TIMEOUT 180 RUN_SERIAL ON)
endif()
