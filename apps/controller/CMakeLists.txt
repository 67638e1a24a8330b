if(TARGET rectify_control AND TARGET rectify_lcmtypes_cpp)
  # The node (everything but the command line), for the process, tests and fuzzers.
  add_library(rectify_controller_node STATIC controller_node.cpp)
  target_include_directories(rectify_controller_node PUBLIC ${PROJECT_SOURCE_DIR}/apps)
  target_link_libraries(rectify_controller_node PUBLIC rectify::control rectify::scenario rectify::lcm_wire rectify_message_bus rectify::lcmtypes_cpp
                        CLI11::CLI11
                        PRIVATE rectify_warnings)

  add_executable(rectify-controller rectify_controller_main.cpp)
  target_link_libraries(rectify-controller PRIVATE rectify_controller_node rectify_cli rectify_warnings)
  rectify_install_programs(rectify-controller)
endif()
