# Scenario files (TOML): everything one simulated run needs, read and checked
# with every refused value named by its key. The controller reads its
# settings from here too; nothing of the simulator itself is linked.
find_package(tomlplusplus QUIET)
if(NOT tomlplusplus_FOUND)
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(TOMLPP REQUIRED IMPORTED_TARGET tomlplusplus)
  add_library(tomlplusplus::tomlplusplus ALIAS PkgConfig::TOMLPP)
endif()

add_library(rectify_scenario STATIC src/scenario.cpp src/controller_config.cpp)
add_library(rectify::scenario ALIAS rectify_scenario)
target_include_directories(rectify_scenario PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rectify_scenario PUBLIC rectify::control tomlplusplus::tomlplusplus PRIVATE rectify_warnings)
target_compile_definitions(rectify_scenario PUBLIC RECTIFY_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
