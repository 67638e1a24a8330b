if(TARGET rectify_sim AND TARGET rectify_lcmtypes_cpp)
  add_executable(rectify-report rectify_report.cpp)
  target_include_directories(rectify-report PRIVATE ${PROJECT_SOURCE_DIR}/apps)
  target_link_libraries(rectify-report PRIVATE rectify::sim rectify::lcmtypes_cpp CLI11::CLI11 rectify_warnings)
  target_compile_definitions(rectify-report PRIVATE
    RECTIFY_VENV_PYTHON="${RECTIFY_VENV}/bin/python"
    RECTIFY_REPORT_PLOT="${CMAKE_CURRENT_SOURCE_DIR}/plot_report.py")
  install(TARGETS rectify-report RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
