# libFuzzer targets (RECTIFY_BUILD_FUZZERS=ON, clang; the whole tree is then
# built with -fsanitize=fuzzer-no-link,address,undefined, see the top-level
# CMakeLists.txt). `rectify_fuzzers` builds them all. scripts/fuzz.sh runs
# every target listed in ${CMAKE_CURRENT_BINARY_DIR}/fuzzers.txt, written
# from the rectify_add_fuzzer() calls below, with its seed corpus
# corpus/<name>/ (checked in), its dictionary <name>.dict if there is one,
# and its OPTIONS (libFuzzer flags).
#
# To add a target: one rectify_add_fuzzer() line, a corpus/<name>/ with a few
# valid inputs, and (for a finding) the crashing input in that corpus plus a
# unit test, so the bug stays fixed.

add_custom_target(rectify_fuzzers)
set_property(GLOBAL PROPERTY RECTIFY_FUZZERS_LIST "")

# rectify_add_fuzzer(<name> SOURCES <files...> [LIBS <libs...>] [OPTIONS <libFuzzer flags...>])
function(rectify_add_fuzzer name)
  cmake_parse_arguments(A "" "" "SOURCES;LIBS;OPTIONS" ${ARGN})
  add_executable(${name} ${A_SOURCES})
  target_link_libraries(${name} PRIVATE ${A_LIBS} rectify_warnings)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  add_dependencies(rectify_fuzzers ${name})
  set(corpus ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
  set(options ${A_OPTIONS})
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${name}.dict)
    list(APPEND options -dict=${CMAKE_CURRENT_SOURCE_DIR}/${name}.dict)
  endif()
  string(REPLACE ";" " " options "${options}")
  # name <TAB> executable <TAB> seed corpus <TAB> options
  set_property(GLOBAL APPEND PROPERTY RECTIFY_FUZZERS_LIST "${name}\t$<TARGET_FILE:${name}>\t${corpus}\t${options}")
endfunction()

# Written when this directory is done, so a target added anywhere below is listed.
function(rectify_write_fuzz_manifest)
  get_property(entries GLOBAL PROPERTY RECTIFY_FUZZERS_LIST)
  string(REPLACE ";" "\n" text "${entries}")
  file(GENERATE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/fuzzers.txt CONTENT "${text}\n")
endfunction()
cmake_language(DEFER CALL rectify_write_fuzz_manifest)

# ---- the targets ----

# Arbitrary call sequences into librectify, checked against the motion-safety contract.
rectify_add_fuzzer(fuzz_librectify SOURCES fuzz_librectify.cpp LIBS rectify::rectify_static)

# Arbitrary bytes as each message type through decode_checked.
if(TARGET rectify_lcm_wire)
  rectify_add_fuzzer(fuzz_lcm_wire SOURCES fuzz_lcm_wire.cpp LIBS rectify::lcm_wire)
endif()

# Arbitrary bytes as a log file through rectify-report's reader and summary.
if(TARGET rectify_report_core)
  rectify_add_fuzzer(fuzz_log_reader SOURCES fuzz_log_reader.cpp LIBS rectify_report_core
    OPTIONS -max_len=65536)
endif()

# Arbitrary text through parse_scenario: the scenario reader and what its
# validation calls (the taught path: program, seam, kinematics), not Bullet.
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(urdfdom REQUIRED)
find_package(tomlplusplus QUIET)  # as sim/CMakeLists.txt: its imported target is not visible here
if(NOT tomlplusplus_FOUND)
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(TOMLPP REQUIRED IMPORTED_TARGET tomlplusplus)
  add_library(tomlplusplus::tomlplusplus ALIAS PkgConfig::TOMLPP)
endif()
add_library(rectify_fuzz_scenario_src STATIC
  ${PROJECT_SOURCE_DIR}/sim/src/scenario.cpp
  ${PROJECT_SOURCE_DIR}/sim/src/program.cpp
  ${PROJECT_SOURCE_DIR}/sim/src/seam.cpp
  ${PROJECT_SOURCE_DIR}/sim/src/kinematics.cpp)
target_include_directories(rectify_fuzz_scenario_src PUBLIC ${PROJECT_SOURCE_DIR}/sim/include)
target_link_libraries(rectify_fuzz_scenario_src PUBLIC rectify::rectify_static Eigen3::Eigen urdfdom::urdfdom_model
  tomlplusplus::tomlplusplus)
target_compile_definitions(rectify_fuzz_scenario_src PUBLIC RECTIFY_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
rectify_add_fuzzer(fuzz_scenario SOURCES fuzz_scenario.cpp LIBS rectify_fuzz_scenario_src
  OPTIONS -max_len=16384)
