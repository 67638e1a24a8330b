rectify_add_gtest(control_unit
  test_robot_link.cpp
  LIBS rectify::control
  LABELS unit)
target_compile_options(control_unit PRIVATE -Werror)

# rectify::data_path's order (label unit).
rectify_add_gtest(scenario_data_path test_data_path.cpp LIBS rectify::scenario LABELS unit)
target_compile_options(scenario_data_path PRIVATE -Werror)

# ControllerCore and ProgramPlayer on the project's URDF, the start seeds on it and on two 7-joint arms (label unit).
foreach(name controller_core program_player start_seeds)
  rectify_add_gtest(control_${name} test_${name}.cpp LIBS rectify::control LABELS unit)
  target_compile_definitions(control_${name} PRIVATE RECTIFY_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_compile_options(control_${name} PRIVATE -Werror)
endforeach()

# The hand-written ER10L-C10 Jacobian of the benchmark against the URDF chain (label unit).
if(TARGET rectify_er10l_analytic)
  rectify_add_gtest(control_er10l_analytic test_er10l_analytic.cpp LIBS rectify::control rectify_er10l_analytic
                    LABELS unit)
  target_compile_definitions(control_er10l_analytic PRIVATE RECTIFY_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_compile_options(control_er10l_analytic PRIVATE -Werror)
endif()
