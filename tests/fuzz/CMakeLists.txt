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
# Inputs up to 64 KiB, each a few hundred ticks: ~450 MB resident under ASan
# from a fresh corpus (its quarantine of freed blocks, the corpus; the live
# heap stays ~30 MB), so a higher limit than fuzz.sh's 512 MB; a single
# allocation over 512 MB is still a finding (-malloc_limit_mb).
if(TARGET rectify_report_core)
  rectify_add_fuzzer(fuzz_log_reader SOURCES fuzz_log_reader.cpp LIBS rectify_report_core
    OPTIONS -max_len=65536 -rss_limit_mb=1024)
endif()

# Each process's message handlers: the real nodes on memq://, fed message
# sequences (raw bytes, corrupted and structurally valid messages).
# The node lives for the whole process: ~450 MB resident under ASan (its
# quarantine of freed blocks included), so a higher limit than fuzz.sh's 512 MB.
if(TARGET rectify_controller_node)
  rectify_add_fuzzer(fuzz_controller_node SOURCES fuzz_controller_node.cpp LIBS rectify_controller_node
    OPTIONS -max_len=4096 -rss_limit_mb=2048)
endif()
if(TARGET rectify_sim_node)
  rectify_add_fuzzer(fuzz_sim_node SOURCES fuzz_sim_node.cpp LIBS rectify_sim_node
    OPTIONS -max_len=4096 -rss_limit_mb=2048)
endif()

# Arbitrary frames from a peer on the loop socket (--loop-socket) into a
# listening MessageBus subscribed as rectify-sim is.
if(TARGET rectify_message_bus)
  rectify_add_fuzzer(fuzz_loop_socket SOURCES fuzz_loop_socket.cpp LIBS rectify_message_bus OPTIONS -max_len=70000)
endif()

# Arbitrary text through parse_scenario and parse_controller_config: the
# scenario and controller-config readers and what their validation calls (the
# taught path: program, seam, kinematics), not Bullet.
if(TARGET rectify_scenario)
  rectify_add_fuzzer(fuzz_scenario SOURCES fuzz_scenario.cpp LIBS rectify::scenario OPTIONS -max_len=16384)
endif()
