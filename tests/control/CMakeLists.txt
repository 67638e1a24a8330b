rectify_add_gtest(control_unit
  test_robot_link.cpp
  LIBS rectify::control
  LABELS unit)
target_compile_options(control_unit PRIVATE -Werror)
