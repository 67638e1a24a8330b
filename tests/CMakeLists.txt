find_package(GTest REQUIRED)
include(GoogleTest)

# rectify_add_gtest(<name> <sources...> [LIBS <libs...>] [LABELS <labels...>])
function(rectify_add_gtest name)
  cmake_parse_arguments(A "" "" "LIBS;LABELS" ${ARGN})
  add_executable(${name} ${A_UNPARSED_ARGUMENTS})
  target_link_libraries(${name} PRIVATE GTest::gtest_main ${A_LIBS} rectify_warnings)
  # Escaped, or gtest_discover_tests keeps only the first label of a list.
  string(REPLACE ";" "\\;" labels "${A_LABELS}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "${labels}")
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
if(RECTIFY_BUILD_APPS)
  add_subdirectory(apps)
endif()

if(RECTIFY_INSTALL_TESTS)
  add_test(NAME librectify_installed_package
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install/run.sh ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR}/install-test)
  set_tests_properties(librectify_installed_package PROPERTIES LABELS "package" TIMEOUT 600)
endif()

# The library and its unit tests again, under ASan + UBSan, as one CTest test.
if(RECTIFY_SANITIZER_TESTS)
  add_test(NAME librectify_asan_ubsan
    COMMAND ${CMAKE_CTEST_COMMAND}
      --build-and-test ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR}/sanitize
      --build-generator ${CMAKE_GENERATOR}
      --build-options -DCMAKE_BUILD_TYPE=RelWithDebInfo -DRECTIFY_SANITIZE=ON
        -DRECTIFY_BUILD_SIM=OFF -DRECTIFY_BUILD_LCM=OFF -DRECTIFY_BUILD_APPS=OFF
        -DRECTIFY_SANITIZER_TESTS=OFF -DRECTIFY_INSTALL_TESTS=OFF
      --test-command ${CMAKE_CTEST_COMMAND} -L unit --no-tests=error -E "librectify_no_allocation|librectify_symbols_libm_only" --output-on-failure)
  set_tests_properties(librectify_asan_ubsan PROPERTIES LABELS "sanitize" TIMEOUT 1200
    ENVIRONMENT "ASAN_OPTIONS=detect_leaks=1:abort_on_error=1;UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1")
endif()

# The fuzzers (tests/fuzz), built with clang in a tree of their own and run
# for about a minute in all, as one CTest test; any finding fails it.
# Longer runs: scripts/fuzz.sh --time SECONDS_PER_TARGET.
if(RECTIFY_FUZZ_TESTS AND RECTIFY_BUILD_LCM AND RECTIFY_BUILD_SIM AND RECTIFY_BUILD_APPS)
  find_program(RECTIFY_CLANG clang)
  find_program(RECTIFY_CLANGXX clang++)
  if(RECTIFY_CLANG AND RECTIFY_CLANGXX)
    add_test(NAME fuzz_smoke
      COMMAND ${CMAKE_CTEST_COMMAND}
        --build-and-test ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR}/fuzz
        --build-generator ${CMAKE_GENERATOR}
        --build-noclean
        --build-target rectify_fuzzers
        --build-options -DCMAKE_C_COMPILER=${RECTIFY_CLANG} -DCMAKE_CXX_COMPILER=${RECTIFY_CLANGXX}
          -DCMAKE_BUILD_TYPE=RelWithDebInfo -DRECTIFY_BUILD_FUZZERS=ON -DRECTIFY_BUILD_TESTS=OFF
          -DRECTIFY_SANITIZER_TESTS=OFF -DRECTIFY_INSTALL_TESTS=OFF -DRECTIFY_FUZZ_TESTS=OFF
          -DRECTIFY_VENV=${RECTIFY_VENV}
        --test-command ${PROJECT_SOURCE_DIR}/scripts/fuzz.sh --build-dir ${CMAKE_BINARY_DIR}/fuzz --no-build
          --fresh --total 60 --jobs 2)
  else()
    add_test(NAME fuzz_smoke COMMAND sh -c "echo 'SKIP: clang not found (scripts/setup.sh installs clang and libclang-rt-14-dev)'; exit 77")
  endif()
  # RUN_SERIAL: it keeps both cores busy for a minute.
  set_tests_properties(fuzz_smoke PROPERTIES LABELS "fuzz" TIMEOUT 1800 SKIP_RETURN_CODE 77 RUN_SERIAL ON)
endif()
