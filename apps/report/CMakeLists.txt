if(TARGET rectify_records AND TARGET rectify_lcmtypes_cpp)
  # Reading, checked decoding and the summary of a log: the tool, its tests
  # and fuzz_log_reader (tests/fuzz) share it.
  add_library(rectify_report_core STATIC log_report.cpp)
  target_include_directories(rectify_report_core PUBLIC ${PROJECT_SOURCE_DIR}/apps)
  target_link_libraries(rectify_report_core PUBLIC rectify::records rectify::lcm_wire CLI11::CLI11
                        PRIVATE rectify_warnings)

  add_executable(rectify-report rectify_report.cpp)
  target_link_libraries(rectify-report PRIVATE rectify_report_core rectify_cli rectify_warnings)
  target_compile_definitions(rectify-report PRIVATE
    RECTIFY_VENV_PYTHON="${RECTIFY_VENV}/bin/python"
    RECTIFY_REPORT_PLOT="${CMAKE_CURRENT_SOURCE_DIR}/plot_report.py")
  install(TARGETS rectify-report RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
