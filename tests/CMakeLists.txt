find_package(GTest REQUIRED)
include(GoogleTest)

# rectify_add_gtest(<name> <sources...> [LIBS <libs...>] [LABELS <labels...>])
function(rectify_add_gtest name)
  cmake_parse_arguments(A "" "" "LIBS;LABELS" ${ARGN})
  add_executable(${name} ${A_UNPARSED_ARGUMENTS})
  target_link_libraries(${name} PRIVATE GTest::gtest_main ${A_LIBS} rectify_warnings)
  # gtest_discover_tests splits a list-valued property however it is escaped
  # (CMake 3.25 writes `LABELS unit property`, which keeps `unit` only), so
  # the discovered tests get their labels from an include file of our own,
  # read by CTest after the discovered list (the tests' names from it).
  list(GET A_LABELS 0 first_label)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "${first_label}")
  list(LENGTH A_LABELS n_labels)
  if(n_labels GREATER 1)
    set(labels_script "${CMAKE_CURRENT_BINARY_DIR}/${name}_labels.cmake")
    file(WRITE "${labels_script}"
      "file(STRINGS \"${CMAKE_CURRENT_BINARY_DIR}/${name}[1]_tests.cmake\" lines REGEX \"^add_test\")\n"
      "foreach(line IN LISTS lines)\n"
      "  if(line MATCHES \"^add_test\\\\( *\\\\[=\\\\[([^]]+)\\\\]=\\\\]\")\n"
      "    set_tests_properties(\"\${CMAKE_MATCH_1}\" PROPERTIES LABELS \"${A_LABELS}\")\n"
      "  endif()\n"
      "endforeach()\n")
    set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES "${labels_script}")
  endif()
endfunction()

add_subdirectory(librectify)
if(RECTIFY_BUILD_CONTROL)
  add_subdirectory(control)
endif()
if(RECTIFY_BUILD_SIM)
  add_subdirectory(sim)
endif()
if(RECTIFY_BUILD_LCM AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/lcm/CMakeLists.txt)
  add_subdirectory(lcm)
endif()
if(RECTIFY_BUILD_SIM AND RECTIFY_BUILD_APPS)
  add_subdirectory(experiment)
endif()
if(RECTIFY_BUILD_SIM AND RECTIFY_BUILD_LCM AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/mp/CMakeLists.txt)
  add_subdirectory(mp)
  add_subdirectory(report)
endif()

add_subdirectory(alloc)
add_subdirectory(targets)
if(RECTIFY_SANITIZE)
  add_subdirectory(sanitize)
endif()
if(RECTIFY_BUILD_APPS)
  add_subdirectory(apps)
endif()

if(RECTIFY_INSTALL_TESTS)
  add_test(NAME librectify_installed_package
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install/run.sh ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR}/install-test)
  set_tests_properties(librectify_installed_package PROPERTIES LABELS "package" TIMEOUT 600)
  # The whole project installed, moved, and run from there (install/installed_project.sh).
  if(TARGET rectify-experiment AND TARGET rectify-sim AND TARGET rectify-controller AND TARGET rectify-report)
    add_test(NAME project_installed_and_moved
      COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install/installed_project.sh ${CMAKE_BINARY_DIR} ${PROJECT_SOURCE_DIR}
              ${CMAKE_BINARY_DIR}/installed-project-test)
    set_tests_properties(project_installed_and_moved PROPERTIES LABELS "package;mp" TIMEOUT 600 SKIP_RETURN_CODE 77)
  endif()
endif()

# ASan + UBSan over everything, and the fuzzers, from ONE clang tree
# (<build>/sanitize, scripts/sanitize.sh: librectify, control, sim, apps,
# every test and the libFuzzer targets, all compiled with
# -fsanitize=fuzzer-no-link,address,undefined):
#   sanitize_build   configures and builds it              FIXTURES_SETUP rectify_sanitize_tree
#   sanitize_suite   runs its whole CTest suite, sanitized  FIXTURES_REQUIRED rectify_sanitize_tree
#   fuzz_smoke       runs its fuzzers, ~2 minutes in all    FIXTURES_REQUIRED rectify_sanitize_tree
# `ctest -L sanitize` or `ctest -L fuzz` brings sanitize_build along (CTest adds
# a fixture's setup test); if the build fails, the other two are not run and
# fail. The nested tree has no meta-tests of its own (no sanitize_*, no
# fuzz_smoke, and no installed-package test: that one builds and installs
# its own unsanitized copy of librectify with the system compiler and builds
# its consumers with cc, so there it would only repeat the main suite's
# run). All three are
# RUN_SERIAL: each keeps both cores busy, and the suite has tests paced by the
# wall clock that must not share the machine with a compiler.
if((RECTIFY_SANITIZER_TESTS OR RECTIFY_FUZZ_TESTS) AND RECTIFY_BUILD_LCM AND RECTIFY_BUILD_SIM AND RECTIFY_BUILD_APPS)
  find_program(RECTIFY_CLANG clang)
  find_program(RECTIFY_CLANGXX clang++)
  set(sanitize_tree ${CMAKE_BINARY_DIR}/sanitize)
  set(sanitize_sh ${PROJECT_SOURCE_DIR}/scripts/sanitize.sh --build-dir ${sanitize_tree} --venv ${RECTIFY_VENV})
  set(sanitize_tests "")
  if(RECTIFY_CLANG AND RECTIFY_CLANGXX AND RECTIFY_VENV)
    add_test(NAME sanitize_build COMMAND ${sanitize_sh} --build-only)
    set_tests_properties(sanitize_build PROPERTIES FIXTURES_SETUP rectify_sanitize_tree LABELS "sanitize;fuzz"
      TIMEOUT 1800 ENVIRONMENT "RECTIFY_CLANG=${RECTIFY_CLANG};RECTIFY_CLANGXX=${RECTIFY_CLANGXX}")
    list(APPEND sanitize_tests sanitize_build)
    if(RECTIFY_SANITIZER_TESTS)
      add_test(NAME sanitize_suite COMMAND ${sanitize_sh} --no-build)
      set_tests_properties(sanitize_suite PROPERTIES FIXTURES_REQUIRED rectify_sanitize_tree LABELS sanitize
        TIMEOUT 1800)
      list(APPEND sanitize_tests sanitize_suite)
    endif()
    if(RECTIFY_FUZZ_TESTS)
      # Longer runs: scripts/fuzz.sh --build-dir <build>/sanitize --no-build --time SECONDS_PER_TARGET.
      add_test(NAME fuzz_smoke
        COMMAND ${PROJECT_SOURCE_DIR}/scripts/fuzz.sh --build-dir ${sanitize_tree} --no-build --fresh --total 120
          --jobs 2)
      set_tests_properties(fuzz_smoke PROPERTIES FIXTURES_REQUIRED rectify_sanitize_tree LABELS fuzz TIMEOUT 900)
      list(APPEND sanitize_tests fuzz_smoke)
    endif()
  else()
    set(why "clang not found (scripts/setup.sh installs clang and libclang-rt-14-dev)")
    if(NOT RECTIFY_VENV)
      set(why "RECTIFY_VENV not set (configure with -DRECTIFY_VENV=<repo>/.venv)")
    endif()
    if(RECTIFY_SANITIZER_TESTS)
      add_test(NAME sanitize_suite COMMAND sh -c "echo 'SKIP: ${why}'; exit 77")
      set_tests_properties(sanitize_suite PROPERTIES LABELS sanitize)
      list(APPEND sanitize_tests sanitize_suite)
    endif()
    if(RECTIFY_FUZZ_TESTS)
      add_test(NAME fuzz_smoke COMMAND sh -c "echo 'SKIP: ${why}'; exit 77")
      set_tests_properties(fuzz_smoke PROPERTIES LABELS fuzz)
      list(APPEND sanitize_tests fuzz_smoke)
    endif()
  endif()
  set_tests_properties(${sanitize_tests} PROPERTIES RUN_SERIAL ON SKIP_RETURN_CODE 77)
endif()
