# Canaries of the sanitized tree (RECTIFY_SANITIZE, scripts/sanitize.sh):
# one deliberate finding per sanitizer must end its process with the report.
#   sanitize.canary.ubsan   signed overflow: "runtime error", fatal (-fno-sanitize-recover=all)
#   sanitize.canary.asan    heap buffer overflow
#   sanitize.canary.lsan    a leak, reported at exit (the suppressions do not hide project code)
add_executable(sanitize_canary canary.c)
set_target_properties(sanitize_canary PROPERTIES C_STANDARD 99)
set(canary_patterns
  "ubsan=runtime error: signed integer overflow"
  "asan=ERROR: AddressSanitizer: heap-buffer-overflow"
  "lsan=ERROR: LeakSanitizer: detected memory leaks")
foreach(entry IN LISTS canary_patterns)
  string(REGEX MATCH "^[a-z]+" kind "${entry}")
  string(REGEX REPLACE "^[a-z]+=" "" pattern "${entry}")
  add_test(NAME sanitize.canary.${kind}
    COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/canary.sh $<TARGET_FILE:sanitize_canary> ${kind} "${pattern}")
  set_tests_properties(sanitize.canary.${kind} PROPERTIES LABELS sanitize TIMEOUT 60)
endforeach()
