cmake_minimum_required(VERSION 3.22)
project(rectify VERSION 0.4.7 LANGUAGES C CXX
        DESCRIPTION "Seam-tracking trajectory rectification"
        HOMEPAGE_URL "https://example.invalid/rectify")

include(GNUInstallDirs)
include(CMakeDependentOption)
# compile_commands.json: what scripts/lint.sh runs clang-tidy with.
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

set(RECTIFY_TOP_LEVEL OFF)
if(CMAKE_SOURCE_DIR STREQUAL PROJECT_SOURCE_DIR)
  set(RECTIFY_TOP_LEVEL ON)
endif()

option(RECTIFY_BUILD_TESTS "Build the CTest suite" ${RECTIFY_TOP_LEVEL})
option(RECTIFY_BUILD_APPS "Build the apps (demo, benchmark, tools)" ${RECTIFY_TOP_LEVEL})
option(RECTIFY_BUILD_CONTROL "Build the controller side (Eigen, urdfdom, toml++): control, scenario, records" ${RECTIFY_TOP_LEVEL})
cmake_dependent_option(RECTIFY_BUILD_SIM "Build the simulator (Bullet)" ${RECTIFY_TOP_LEVEL} "RECTIFY_BUILD_CONTROL" OFF)
option(RECTIFY_BUILD_LCM "Build the LCM types and processes (needs lcm from .venv)" ${RECTIFY_TOP_LEVEL})
option(RECTIFY_SANITIZE "Build everything with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(RECTIFY_SANITIZER_TESTS
  "Register CTest tests that build the whole project again with clang under ASan+UBSan (<build>/sanitize) and run its whole suite there"
  ${RECTIFY_TOP_LEVEL})
option(RECTIFY_INSTALL_TESTS "Register a CTest test that installs and builds a consumer against the package" ${RECTIFY_TOP_LEVEL})
option(RECTIFY_BUILD_FUZZERS "Build the libFuzzer targets of tests/fuzz (clang; everything under ASan + UBSan)" OFF)
option(RECTIFY_FUZZ_TESTS "Register a CTest test that runs the fuzzers of the sanitizer tree (<build>/sanitize) briefly" ${RECTIFY_TOP_LEVEL})
set(RECTIFY_VENV "" CACHE PATH "Project Python virtual environment (lcm, numpy, matplotlib)")

if(RECTIFY_SANITIZE AND NOT RECTIFY_BUILD_FUZZERS)
  # (With the fuzzers the same flags, plus the coverage instrumentation, come below.)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined)
endif()

if(RECTIFY_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang" OR NOT CMAKE_C_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR
      "rectify: RECTIFY_BUILD_FUZZERS needs clang (libFuzzer), but the compilers are "
      "${CMAKE_C_COMPILER_ID} / ${CMAKE_CXX_COMPILER_ID}.\n"
      "Use a build tree of its own: -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ "
      "(scripts/setup.sh installs clang; scripts/fuzz.sh configures, builds and runs the fuzzers).")
  endif()
  include(CheckCXXSourceCompiles)
  set(CMAKE_REQUIRED_LINK_OPTIONS -fsanitize=fuzzer,address,undefined)
  check_cxx_source_compiles([[
    #include <cstddef>
    #include <cstdint>
    extern "C" int LLVMFuzzerTestOneInput(const uint8_t*, size_t) { return 0; }]] RECTIFY_HAVE_LIBFUZZER)
  unset(CMAKE_REQUIRED_LINK_OPTIONS)
  if(NOT RECTIFY_HAVE_LIBFUZZER)
    message(FATAL_ERROR
      "rectify: clang cannot link -fsanitize=fuzzer,address,undefined: the sanitizer and libFuzzer "
      "runtimes are missing (Debian 12: apt-get install libclang-rt-14-dev; scripts/setup.sh does).")
  endif()
  # Every library is instrumented (coverage for libFuzzer, ASan, UBSan); the
  # fuzz executables add libFuzzer's main (tests/fuzz/CMakeLists.txt). Every
  # other executable (the tests, the apps: RECTIFY_SANITIZE=ON with the tests
  # on, as CTest's sanitize_build does) links the same objects without
  # libFuzzer: the sanitizer runtime answers the coverage callbacks.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
    -fsanitize-coverage-ignorelist=${PROJECT_SOURCE_DIR}/tests/fuzz/coverage_ignore.txt)
  add_link_options(-fsanitize=address,undefined)
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)

# Warnings are per target: rectify_warnings is linked privately where wanted.
add_library(rectify_warnings INTERFACE)
target_compile_options(rectify_warnings INTERFACE
  $<$<COMPILE_LANG_AND_ID:C,GNU,Clang>:-Wall -Wextra -pedantic -Wshadow -Wconversion -Wno-sign-conversion>
  $<$<COMPILE_LANG_AND_ID:CXX,GNU,Clang>:-Wall -Wextra -pedantic -Wshadow>)

# ---- install layout (README.md, "Install") ----
# <prefix>/bin        the programs, with RPATH $ORIGIN/../lib
# <prefix>/lib        librectify, and liblcm from the venv (lcmtypes/)
# <prefix>/share/rectify   urdf/, scenarios/, the plot scripts (apps/...):
#                     what rectify::data_path finds beside <exe>/../share/rectify
# <prefix>/share/java rectify_lcmtypes.jar, lcm.jar (rectify-spy)
set(RECTIFY_INSTALL_DATADIR ${CMAKE_INSTALL_DATADIR}/rectify)
file(RELATIVE_PATH _rectify_bin_to_lib ${CMAKE_INSTALL_FULL_BINDIR} ${CMAKE_INSTALL_FULL_LIBDIR})
file(RELATIVE_PATH _rectify_bin_to_data ${CMAKE_INSTALL_FULL_BINDIR} ${CMAKE_INSTALL_FULL_DATADIR}/rectify)
if(NOT _rectify_bin_to_data STREQUAL "../share/rectify")
  message(WARNING "rectify: the installed programs look for their data in <bin>/../share/rectify, but "
    "CMAKE_INSTALL_BINDIR/CMAKE_INSTALL_DATADIR put it at <bin>/${_rectify_bin_to_data}; "
    "set RECTIFY_DATA_DIR=${CMAKE_INSTALL_FULL_DATADIR}/rectify when running them.")
endif()

# rectify_install_programs(<target>...): install to bin, finding the libraries
# of <prefix>/lib (librectify, liblcm) relative to themselves, so that an
# installed tree runs from any prefix without LD_LIBRARY_PATH or the venv.
function(rectify_install_programs)
  set_target_properties(${ARGN} PROPERTIES INSTALL_RPATH "$ORIGIN/${_rectify_bin_to_lib}")
  install(TARGETS ${ARGN} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endfunction()

add_subdirectory(librectify)
if(RECTIFY_BUILD_CONTROL)
  add_subdirectory(control)
  add_subdirectory(scenario)
  add_subdirectory(records)
endif()

if(RECTIFY_BUILD_TESTS)
  enable_testing()
endif()

if(RECTIFY_BUILD_LCM)
  add_subdirectory(lcmtypes)
endif()
if(RECTIFY_BUILD_SIM)
  add_subdirectory(sim)
endif()
if(RECTIFY_BUILD_APPS)
  add_subdirectory(apps)
endif()
if(RECTIFY_BUILD_CONTROL)
  # The data the programs find through rectify::data_path.
  install(DIRECTORY urdf scenarios DESTINATION ${RECTIFY_INSTALL_DATADIR})
endif()
if(RECTIFY_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(RECTIFY_BUILD_FUZZERS)
  add_subdirectory(tests/fuzz)
endif()
