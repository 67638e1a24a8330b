# librectify unit and property tests (GoogleTest, C++17 including the C header).
#
#   librectify_unit      closed-form and directed tests               label: unit
#   librectify_property  randomised invariants with fixed seeds        labels: unit;property
#                        case count: env RECTIFY_PROPERTY_CASES (default 200),
#                        base seed:  env RECTIFY_PROPERTY_SEED (default 20240607)
#   librectify_c99       the header and the API from a strict C99 TU   label: unit
#
# rectify_add_gtest (tests/CMakeLists.txt) links GTest::gtest_main and the
# project's rectify_warnings; every target here adds -Werror, so "the header
# compiles warning-free as C++ and as C99" is checked by building this
# directory (test_header.cpp and c99_api.c add stricter flags still).

rectify_add_gtest(librectify_unit
  test_theorem1.cpp
  test_dls_inverse.cpp
  test_dls_fast_path.cpp
  test_all_finite.cpp
  test_step_fast_path.cpp
  test_kinematics_fault.cpp
  test_masks.cpp
  test_limits.cpp
  test_rejection.cpp
  test_sensor_loss.cpp
  test_bumpless.cpp
  test_header.cpp
  test_resume.cpp
  test_proportional.cpp
  test_predictive.cpp
  test_motion_safety.cpp
  test_task_output.cpp
  test_config_check.cpp
  test_seam_model.cpp
  LIBS rectify::rectify_static rectify_warnings
  LABELS unit)
target_compile_options(librectify_unit PRIVATE -Werror)
# (-Wuseless-cast is gcc's only; clang builds the sanitizer tree.)
set_source_files_properties(test_header.cpp PROPERTIES COMPILE_OPTIONS
  "-Wold-style-cast;-Wzero-as-null-pointer-constant;$<$<CXX_COMPILER_ID:GNU>:-Wuseless-cast>;-Wcast-qual;-Wconversion;-Wsign-conversion")

rectify_add_gtest(librectify_property
  test_property.cpp
  LIBS rectify::rectify_static rectify_warnings
  LABELS unit property)
target_compile_options(librectify_property PRIVATE -Werror)

# A C99 translation unit including rectify.h, compiled with exactly
# -std=c99 -Wall -Wextra -pedantic -Werror (plus the project's C warnings).
rectify_add_gtest(librectify_c99
  c99_api.c
  test_c99_api.cpp
  LIBS rectify::rectify_static rectify_warnings
  LABELS unit)
set_target_properties(librectify_c99 PROPERTIES
  C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_compile_options(librectify_c99 PRIVATE
  $<$<COMPILE_LANGUAGE:C>:-std=c99 -Wall -Wextra -pedantic -Werror>
  $<$<COMPILE_LANGUAGE:CXX>:-Werror>)
