if(TARGET rectify_records AND TARGET rectify_lcmtypes_cpp)
  # Reading, checked decoding and the summary of a log: the tool, its tests
  # and fuzz_log_reader (tests/fuzz) share it.
  add_library(rectify_report_core STATIC log_report.cpp)
  target_include_directories(rectify_report_core PUBLIC ${PROJECT_SOURCE_DIR}/apps)
  target_link_libraries(rectify_report_core PUBLIC rectify::records rectify::lcm_wire CLI11::CLI11
                        PRIVATE rectify_warnings)

  # The plot script is found as a data file (apps/report/plot_report.py under
  # $RECTIFY_DATA_DIR, <prefix>/share/rectify or the source tree) and run with
  # $RECTIFY_PYTHON, the venv's Python or python3 (common/plots.hpp).
  add_executable(rectify-report rectify_report.cpp)
  target_link_libraries(rectify-report PRIVATE rectify_report_core rectify::data_path rectify_cli rectify_warnings)
  target_compile_definitions(rectify-report PRIVATE RECTIFY_VENV_DIR="${RECTIFY_VENV}")
  rectify_install_programs(rectify-report)
  install(PROGRAMS plot_report.py DESTINATION ${RECTIFY_INSTALL_DATADIR}/apps/report)
endif()
