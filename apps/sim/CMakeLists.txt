if(TARGET rectify_sim AND TARGET rectify_lcmtypes_cpp)
  # The node (everything but the command line), for the process, tests and fuzzers.
  add_library(rectify_sim_node STATIC sim_node.cpp)
  target_include_directories(rectify_sim_node PUBLIC ${PROJECT_SOURCE_DIR}/apps)
  target_link_libraries(rectify_sim_node PUBLIC rectify::sim rectify::lcmtypes_cpp rectify_message_bus CLI11::CLI11
                        PRIVATE rectify_warnings)

  add_executable(rectify-sim rectify_sim_main.cpp)
  target_link_libraries(rectify-sim PRIVATE rectify_sim_node rectify_warnings)
  rectify_install_programs(rectify-sim)
endif()
