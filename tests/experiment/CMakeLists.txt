# rectify-experiment: its rules (gtest) and a reduced grid of the paper's
# experiment checked for the paper's trends (CTest label `experiment`).
if(NOT TARGET rectify-experiment)
  return()
endif()

rectify_add_gtest(experiment_core ${CMAKE_CURRENT_SOURCE_DIR}/test_experiment_core.cpp
                  LIBS rectify_experiment_core LABELS experiment)

if(RECTIFY_VENV)
  set(experiment_python ${RECTIFY_VENV}/bin/python)
else()
  find_package(Python3 REQUIRED COMPONENTS Interpreter)
  set(experiment_python ${Python3_EXECUTABLE})
endif()
set(check ${experiment_python} ${CMAKE_CURRENT_SOURCE_DIR}/check_experiment.py)
set(out ${CMAKE_CURRENT_BINARY_DIR}/reduced_jobs2)

# The reduced grid, once, on 2 workers; the checks below read its files.
add_test(NAME experiment_reduced_grid COMMAND ${check} run $<TARGET_FILE:rectify-experiment> ${out} 2)
set_tests_properties(experiment_reduced_grid PROPERTIES FIXTURES_SETUP experiment_reduced TIMEOUT 300)

foreach(name speed ki04 ki04_stable kp files fig5 predictive)
  add_test(NAME experiment_${name} COMMAND ${check} ${name} ${out})
  set_tests_properties(experiment_${name} PROPERTIES FIXTURES_REQUIRED experiment_reduced TIMEOUT 60)
endforeach()
add_test(NAME experiment_jobs_invariance
  COMMAND ${check} jobs $<TARGET_FILE:rectify-experiment> ${out} ${CMAKE_CURRENT_BINARY_DIR}/reduced_jobs1)
set_tests_properties(experiment_jobs_invariance PROPERTIES FIXTURES_REQUIRED experiment_reduced TIMEOUT 300)
# The scalar loop model behind the README's explanation of the kp mode.
add_test(NAME experiment_loop_model_claims
  COMMAND ${experiment_python} ${PROJECT_SOURCE_DIR}/scripts/loop_model.py --check)
set_tests_properties(experiment_loop_model_claims PROPERTIES TIMEOUT 120 LABELS experiment)
# Why the paper scenario's kp is "pulse": held, kp = -0.2 diverges at ki = 0.4.
add_test(NAME experiment_held_kp_diverges_at_ki04
  COMMAND ${check} hold $<TARGET_FILE:rectify-experiment> ${CMAKE_CURRENT_BINARY_DIR}/held_kp)
set_tests_properties(experiment_held_kp_diverges_at_ki04 PROPERTIES TIMEOUT 120)

# Bad flags are refused before any run starts.
set(bad_flags "--jobs=0" "--repeats=0" "--kis=-0.1" "--speeds=0" "--length-mm=1" "--scenario=/nonexistent.toml" "--proportional=sometimes")
set(refuse_tests "")
foreach(bad ${bad_flags})
  string(MAKE_C_IDENTIFIER "${bad}" id)
  add_test(NAME experiment_refuses${id}
    COMMAND ${check} refuse $<TARGET_FILE:rectify-experiment> ${bad} --out ${CMAKE_CURRENT_BINARY_DIR}/refused)
  list(APPEND refuse_tests experiment_refuses${id})
endforeach()
set_tests_properties(${refuse_tests} PROPERTIES TIMEOUT 60)

set_tests_properties(experiment_reduced_grid experiment_speed experiment_ki04 experiment_ki04_stable
  experiment_kp experiment_files experiment_fig5 experiment_predictive experiment_held_kp_diverges_at_ki04
  experiment_jobs_invariance ${refuse_tests} PROPERTIES LABELS experiment)

# The grid over LCM (two processes per run, lockstep) equals the in-process grid.
if(TARGET rectify-sim AND TARGET rectify-controller)
  add_test(NAME experiment_lcm_matches_in_process
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/lcm_matches_in_process.sh $<TARGET_FILE:rectify-experiment>
            ${CMAKE_CURRENT_BINARY_DIR}/lcm_vs_inproc)
  set_tests_properties(experiment_lcm_matches_in_process PROPERTIES LABELS "experiment;mp" SKIP_RETURN_CODE 77
                       TIMEOUT 300)
endif()
