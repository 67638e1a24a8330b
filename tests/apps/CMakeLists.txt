# Command lines of every binary (CTest label `cli`): --help and --version,
# the exit codes, and bad flags, values, scenario files and output paths
# refused with exit 2 before any run, naming the flag or key and the value.
find_package(Python3 REQUIRED COMPONENTS Interpreter)

set(cli_binaries rectify-run rectify-sim rectify-controller rectify-experiment rectify-demo rectify-bench
    rectify-bullet-bench)
foreach(bin ${cli_binaries})
  if(NOT TARGET ${bin})
    continue()
  endif()
  string(MAKE_C_IDENTIFIER "${bin}" id)
  add_test(NAME cli_${id}
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/cli_checks.py --version ${PROJECT_VERSION}
            --source ${PROJECT_SOURCE_DIR} --work ${CMAKE_CURRENT_BINARY_DIR}/work ${bin} $<TARGET_FILE:${bin}>)
  set_tests_properties(cli_${id} PROPERTIES LABELS cli TIMEOUT 120)
endforeach()

# rectify-controller's node in bridge mode on memq://, driven tick by tick (label unit).
if(TARGET rectify_controller_node)
  rectify_add_gtest(controller_node_bridge test_controller_node.cpp LIBS rectify_controller_node LABELS unit)
  target_compile_definitions(controller_node_bridge PRIVATE RECTIFY_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_compile_options(controller_node_bridge PRIVATE -Werror)
endif()
