if(TARGET rectify-report AND TARGET rectify-sim AND TARGET rectify-controller AND RECTIFY_VENV)
  add_test(NAME report_on_logged_run
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/report_on_logged_run.sh ${CMAKE_BINARY_DIR} ${RECTIFY_VENV}
            ${PROJECT_SOURCE_DIR}/tests/mp/short.toml ${CMAKE_CURRENT_BINARY_DIR}/work)
  set_tests_properties(report_on_logged_run PROPERTIES LABELS "mp;report" SKIP_RETURN_CODE 77 TIMEOUT 180 RUN_SERIAL ON)
endif()
