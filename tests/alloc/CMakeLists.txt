add_executable(alloc_count alloc_count.c)
set_target_properties(alloc_count PROPERTIES C_STANDARD 99)
target_link_libraries(alloc_count PRIVATE rectify::rectify_static m)
add_test(NAME librectify_no_allocation COMMAND alloc_count)
set_tests_properties(librectify_no_allocation PROPERTIES LABELS unit)

add_test(NAME librectify_symbols_libm_only
  COMMAND ${CMAKE_COMMAND} -DNM=${CMAKE_NM} -DLIB=$<TARGET_FILE:rectify_static> -P ${CMAKE_CURRENT_SOURCE_DIR}/check_symbols.cmake)
set_tests_properties(librectify_symbols_libm_only PROPERTIES LABELS unit)
