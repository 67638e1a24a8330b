# Scenario files (TOML): everything one simulated run needs, read and checked
# with every refused value named by its key. The controller reads its
# settings from here too; nothing of the simulator itself is linked.
find_package(tomlplusplus QUIET)
if(NOT tomlplusplus_FOUND)
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(TOMLPP REQUIRED IMPORTED_TARGET tomlplusplus)
  add_library(tomlplusplus::tomlplusplus ALIAS PkgConfig::TOMLPP)
endif()

# Where a relative data path (robot.urdf, scenarios/paper.toml, the plot
# scripts) is found: $RECTIFY_DATA_DIR, <exe>/../share/rectify, the source
# tree (RECTIFY_SOURCE_DIR). Standard library only, so that rectify-report
# uses it without the scenario's dependencies.
add_library(rectify_data_path STATIC src/data_path.cpp)
add_library(rectify::data_path ALIAS rectify_data_path)
target_include_directories(rectify_data_path PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_definitions(rectify_data_path PRIVATE RECTIFY_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(rectify_data_path PRIVATE rectify_warnings)

add_library(rectify_scenario STATIC src/scenario.cpp src/controller_config.cpp)
add_library(rectify::scenario ALIAS rectify_scenario)
target_include_directories(rectify_scenario PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rectify_scenario PUBLIC rectify::control rectify::data_path tomlplusplus::tomlplusplus
                      PRIVATE rectify_warnings)
# The source tree, for the tests' own paths (tests/mp/short.toml, ...).
target_compile_definitions(rectify_scenario PUBLIC RECTIFY_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
