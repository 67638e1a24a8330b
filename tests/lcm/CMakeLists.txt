# LCM type tests (label: lcm). No network at all: encode/decode in memory,
# hex files in the build tree, and memq:// where a transport is needed.
#
# Cross-language vectors: one fixed, fully populated instance of every
# rectify type, restated independently in C, C++, Python and Java.
#   lcm.c.encode_vectors         C encodes all types to vectors/c/*.hex and decodes them back
#   lcm.c.checked_in_vectors     C decodes the checked-in tests/lcm/vectors/*.hex: every
#                                field, same bytes (the wire bytes did not drift)
#   lcm.cpp.CrossLanguage.*      C++ decodes the C vectors (every field), re-encodes the
#                                same bytes; C++ encoding matches the checked-in vectors
#   lcm.python.decode_c_vectors  Python decodes the C vectors (every field, every slot
#                                covered), re-encodes the same bytes
#   lcm.java.decode_c_vectors    Java decodes the C vectors (every public field by
#                                reflection), re-encodes the same bytes
#   lcm.{python,java}.checked_in_vectors   the same on the checked-in vectors
#   lcm.python.encode_vectors    Python encodes to vectors/python/*.hex, decodes them back
#   lcm.c.decode_python_vectors  C decodes the Python vectors, every field, same bytes
# Fingerprints against the checked-in tests/lcm/fingerprints.txt:
#   lcm.c.fingerprints, lcm.python.fingerprints, lcm.cpp.Fingerprints.*
# lcm-spy:
#   lcm.java.spy_type_database   lcm.spy.LCMTypeDatabase (what lcm-spy uses) finds every
#                                type by fingerprint from $CLASSPATH and decodes the vectors
#   lcm.spy.script               apps/rectify-spy: --help, missing-jar error, and a launch
#                                through the venv's lcm-spy with a stand-in java
# Transport:
#   lcm.cpp.Memq.*, lcm.python.memq   publish/subscribe over memq://
#   lcm.MessageBusTest.*         the servo loop over a Unix socket beside LCM (memq://):
#                                routing, malformed frames, one peer at a time, restarts,
#                                a peer that does not read, the socket file's rights
include(GoogleTest)
find_package(Java 1.8 REQUIRED COMPONENTS Runtime Development)
include(UseJava)

set(vec_src ${CMAKE_CURRENT_SOURCE_DIR}/vectors)
set(vec_c ${CMAKE_CURRENT_BINARY_DIR}/vectors/c)
set(vec_py ${CMAKE_CURRENT_BINARY_DIR}/vectors/python)
set(fingerprints ${CMAKE_CURRENT_SOURCE_DIR}/fingerprints.txt)

# ---- C ----
add_executable(lcm_vectors_c vectors_c.c)
target_link_libraries(lcm_vectors_c PRIVATE rectify::lcmtypes_c rectify_warnings)
set_target_properties(lcm_vectors_c PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_compile_options(lcm_vectors_c PRIVATE -Werror)

file(MAKE_DIRECTORY ${vec_c} ${vec_py})
add_test(NAME lcm.c.encode_vectors COMMAND lcm_vectors_c encode ${vec_c})
set_tests_properties(lcm.c.encode_vectors PROPERTIES FIXTURES_SETUP lcm_c_vectors)
add_test(NAME lcm.c.checked_in_vectors COMMAND lcm_vectors_c decode ${vec_src} --checked-in)
add_test(NAME lcm.c.fingerprints COMMAND lcm_vectors_c fingerprints ${fingerprints})
add_test(NAME lcm.c.decode_python_vectors COMMAND lcm_vectors_c decode ${vec_py})
set_tests_properties(lcm.c.decode_python_vectors PROPERTIES FIXTURES_REQUIRED lcm_python_vectors)
set(lcm_tests lcm.c.encode_vectors lcm.c.checked_in_vectors lcm.c.fingerprints lcm.c.decode_python_vectors)

# ---- C++ (GoogleTest) ----
add_executable(lcm_vectors_cpp vectors_cpp.cpp)
target_link_libraries(lcm_vectors_cpp PRIVATE GTest::gtest_main rectify::lcmtypes_cpp rectify::lcmtypes_c
  rectify_warnings)
target_compile_options(lcm_vectors_cpp PRIVATE -Werror)
# Paths compiled in (each overridable by the environment variable of the same name).
target_compile_definitions(lcm_vectors_cpp PRIVATE
  RECTIFY_LCM_C_VECTORS="${vec_c}"
  RECTIFY_LCM_GOLDEN_VECTORS="${vec_src}"
  RECTIFY_LCM_FINGERPRINTS="${fingerprints}")
gtest_discover_tests(lcm_vectors_cpp
  TEST_PREFIX lcm.cpp.
  DISCOVERY_TIMEOUT 60
  PROPERTIES LABELS lcm FIXTURES_REQUIRED lcm_c_vectors)

# ---- Python (the project venv) ----
if(RECTIFY_VENV AND EXISTS "${RECTIFY_VENV}/bin/python")
  set(py ${RECTIFY_VENV}/bin/python)
  set(py_script ${CMAKE_CURRENT_SOURCE_DIR}/lcm_vectors.py)
  add_test(NAME lcm.python.encode_vectors COMMAND ${py} ${py_script} encode ${vec_py})
  set_tests_properties(lcm.python.encode_vectors PROPERTIES FIXTURES_SETUP lcm_python_vectors)
  add_test(NAME lcm.python.decode_c_vectors COMMAND ${py} ${py_script} decode ${vec_c})
  set_tests_properties(lcm.python.decode_c_vectors PROPERTIES FIXTURES_REQUIRED lcm_c_vectors)
  add_test(NAME lcm.python.checked_in_vectors COMMAND ${py} ${py_script} decode ${vec_src})
  add_test(NAME lcm.python.fingerprints COMMAND ${py} ${py_script} fingerprints ${fingerprints})
  add_test(NAME lcm.python.memq COMMAND ${py} ${py_script} memq)
  set(py_tests lcm.python.encode_vectors lcm.python.decode_c_vectors lcm.python.checked_in_vectors
               lcm.python.fingerprints lcm.python.memq)
  # Only the build tree's package: no stale `rectify` from elsewhere, no user site.
  set_tests_properties(${py_tests} PROPERTIES
    ENVIRONMENT "PYTHONPATH=${RECTIFY_LCM_PYTHON_DIR};PYTHONNOUSERSITE=1;PYTHONDONTWRITEBYTECODE=1")
  list(APPEND lcm_tests ${py_tests})
else()
  message(WARNING "rectify: RECTIFY_VENV not set (or has no bin/python): the Python LCM tests are not "
                  "registered, and lcm.c.decode_python_vectors will fail. Configure with -DRECTIFY_VENV=<repo>/.venv.")
endif()

# ---- Java ----
set(CMAKE_JAVA_COMPILE_FLAGS --release 8 -Xlint:-options -encoding UTF-8)
add_jar(rectify_lcm_tests_java
  SOURCES LcmVectors.java LcmSpyCheck.java
  INCLUDE_JARS lcm-java rectify_lcmtypes_java
  OUTPUT_NAME rectify_lcm_tests
  OUTPUT_DIR ${CMAKE_CURRENT_BINARY_DIR})
unset(CMAKE_JAVA_COMPILE_FLAGS)
get_target_property(lcm_tests_jar rectify_lcm_tests_java JAR_FILE)
get_target_property(rectify_jar rectify_lcmtypes_java JAR_FILE)

add_test(NAME lcm.java.decode_c_vectors
  COMMAND ${Java_JAVA_EXECUTABLE} -Djava.awt.headless=true
          -cp "${RECTIFY_LCM_JAR}:${rectify_jar}:${lcm_tests_jar}" LcmVectors decode ${vec_c})
set_tests_properties(lcm.java.decode_c_vectors PROPERTIES
  FIXTURES_REQUIRED lcm_c_vectors ENVIRONMENT "CLASSPATH=")
add_test(NAME lcm.java.checked_in_vectors
  COMMAND ${Java_JAVA_EXECUTABLE} -Djava.awt.headless=true
          -cp "${RECTIFY_LCM_JAR}:${rectify_jar}:${lcm_tests_jar}" LcmVectors decode ${vec_src})
set_tests_properties(lcm.java.checked_in_vectors PROPERTIES ENVIRONMENT "CLASSPATH=")
# As lcm-spy sees it: java -cp holds what the wheel's launcher puts there (lcm.jar,
# jchart2d and its dependencies), the rectify jar only $CLASSPATH (apps/rectify-spy).
get_filename_component(lcm_java_dir ${RECTIFY_LCM_JAR} DIRECTORY)
set(spy_cp ${RECTIFY_LCM_JAR})
foreach(j jchart2d-3.2.2.jar xmlgraphics-commons-1.3.1.jar jide-oss-2.9.7.jar)
  if(EXISTS ${lcm_java_dir}/${j})
    string(APPEND spy_cp ":${lcm_java_dir}/${j}")
  endif()
endforeach()
add_test(NAME lcm.java.spy_type_database
  COMMAND ${Java_JAVA_EXECUTABLE} -Djava.awt.headless=true
          -cp "${spy_cp}:${lcm_tests_jar}" LcmSpyCheck ${fingerprints} ${vec_c})
set_tests_properties(lcm.java.spy_type_database PROPERTIES
  FIXTURES_REQUIRED lcm_c_vectors ENVIRONMENT "CLASSPATH=${rectify_jar}")
list(APPEND lcm_tests lcm.java.decode_c_vectors lcm.java.checked_in_vectors lcm.java.spy_type_database)

# ---- apps/rectify-spy ----
get_filename_component(rectify_root ${CMAKE_CURRENT_SOURCE_DIR}/../.. ABSOLUTE)
if(RECTIFY_VENV)
  add_test(NAME lcm.spy.script
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/test_rectify_spy.sh ${rectify_root}/apps/rectify-spy
            ${CMAKE_BINARY_DIR} ${RECTIFY_VENV})
  list(APPEND lcm_tests lcm.spy.script)
endif()

set_tests_properties(${lcm_tests} PROPERTIES LABELS lcm TIMEOUT 120)

# ---- apps/common: checked decoding (lcm_wire.hpp) and the rate-limited RejectLog ----
#   lcm.Wire.*              every malformation refused with its kind and no allocation;
#                           every valid message accepted, decoding as the generated decoder
#   lcm.MalformedCounter.*, lcm.SubscribeChecked.*   counting, memq:// subscriptions
#   lcm.RejectLog.*         one line per reason per second, injected clock
#   lcm.wire.layouts_match_lcm   lcm_wire.hpp's layout tables against lcm-gen's Python
if(TARGET rectify_lcm_wire)
  add_executable(lcm_wire_tests test_wire.cpp test_reject_log.cpp alloc_counter.cpp)
  target_link_libraries(lcm_wire_tests PRIVATE GTest::gtest_main rectify::lcm_wire rectify_warnings)
  target_compile_options(lcm_wire_tests PRIVATE -Werror)
  target_compile_definitions(lcm_wire_tests PRIVATE RECTIFY_LCM_GOLDEN_VECTORS="${vec_src}"
    RECTIFY_FUZZ_CORPUS="${PROJECT_SOURCE_DIR}/tests/fuzz/corpus")
  gtest_discover_tests(lcm_wire_tests TEST_PREFIX lcm. DISCOVERY_TIMEOUT 60 PROPERTIES LABELS lcm TIMEOUT 120)

  # The servo loop over a Unix socket beside LCM (apps/common/message_bus.hpp).
  add_executable(lcm_message_bus_tests test_message_bus.cpp)
  target_link_libraries(lcm_message_bus_tests PRIVATE GTest::gtest_main rectify_message_bus rectify_warnings)
  target_compile_options(lcm_message_bus_tests PRIVATE -Werror)
  gtest_discover_tests(lcm_message_bus_tests TEST_PREFIX lcm. DISCOVERY_TIMEOUT 60 PROPERTIES LABELS lcm TIMEOUT 60)

  add_executable(lcm_wire_layouts wire_layouts.cpp)
  target_link_libraries(lcm_wire_layouts PRIVATE rectify::lcm_wire rectify_warnings)
  if(RECTIFY_VENV AND EXISTS "${RECTIFY_VENV}/bin/python")
    add_test(NAME lcm.wire.layouts_match_lcm
      COMMAND ${RECTIFY_VENV}/bin/python ${CMAKE_CURRENT_SOURCE_DIR}/check_wire_layouts.py $<TARGET_FILE:lcm_wire_layouts>)
    set_tests_properties(lcm.wire.layouts_match_lcm PROPERTIES LABELS lcm TIMEOUT 60
      ENVIRONMENT "PYTHONPATH=${RECTIFY_LCM_PYTHON_DIR};PYTHONNOUSERSITE=1;PYTHONDONTWRITEBYTECODE=1")
  endif()
endif()
