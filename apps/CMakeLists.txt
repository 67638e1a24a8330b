# Apps: the ideal-plant demonstration, the benchmark, and (with the simulator
# and LCM) the processes and tools.
find_package(CLI11 REQUIRED)

# common/cli.hpp: the exit codes, --version and validators every binary shares.
add_library(rectify_cli INTERFACE)
target_include_directories(rectify_cli INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(rectify_cli INTERFACE CLI11::CLI11 rectify::rectify_static)

add_library(rectify_er10l_analytic STATIC common/er10l_analytic.c)
target_include_directories(rectify_er10l_analytic PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
set_target_properties(rectify_er10l_analytic PROPERTIES C_STANDARD 99)
target_link_libraries(rectify_er10l_analytic PRIVATE rectify_warnings m)

add_executable(rectify-demo rectify_demo.cpp)
target_link_libraries(rectify-demo PRIVATE rectify::rectify_static rectify_cli rectify_warnings)

add_executable(rectify-bench rectify_bench.cpp)
target_link_libraries(rectify-bench PRIVATE rectify::rectify_static rectify_er10l_analytic
                      rectify_cli rectify_warnings)
find_package(Eigen3 3.3 NO_MODULE)
if(TARGET Eigen3::Eigen)
  target_link_libraries(rectify-bench PRIVATE Eigen3::Eigen)
endif()
find_package(orocos_kdl QUIET)
if(orocos_kdl_FOUND)
  target_compile_definitions(rectify-bench PRIVATE RECTIFY_BENCH_HAVE_KDL)
  target_include_directories(rectify-bench SYSTEM PRIVATE ${orocos_kdl_INCLUDE_DIRS})
  target_link_libraries(rectify-bench PRIVATE ${orocos_kdl_LIBRARIES})
endif()

rectify_install_programs(rectify-demo rectify-bench)

# Checked decoding of the LCM messages (header-only, common/lcm_wire.hpp):
# for the nodes, rectify-report, the tests and the fuzzers.
if(TARGET rectify_lcmtypes_cpp)
  add_library(rectify_lcm_wire INTERFACE)
  add_library(rectify::lcm_wire ALIAS rectify_lcm_wire)
  target_include_directories(rectify_lcm_wire INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(rectify_lcm_wire INTERFACE rectify::lcmtypes_cpp rectify::rectify_static)

  # LCM, and the servo loop over a Unix socket (--loop-socket): for both nodes.
  add_library(rectify_message_bus STATIC common/message_bus.cpp)
  target_link_libraries(rectify_message_bus PUBLIC rectify::lcm_wire PRIVATE rectify_warnings)
endif()

foreach(sub run sim controller experiment report)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${sub}/CMakeLists.txt)
    add_subdirectory(${sub})
  endif()
endforeach()
