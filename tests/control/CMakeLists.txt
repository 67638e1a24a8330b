rectify_add_gtest(control_unit
  test_robot_link.cpp
  LIBS rectify::control
  LABELS unit)
target_compile_options(control_unit PRIVATE -Werror)

# rectify::data_path's order (label unit).
rectify_add_gtest(scenario_data_path test_data_path.cpp LIBS rectify::scenario LABELS unit)
target_compile_options(scenario_data_path PRIVATE -Werror)
