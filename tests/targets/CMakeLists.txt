# The targets draw the architecture's line: what faces a real robot does not
# carry the simulator (label: package).
if(TARGET rectify-controller AND TARGET rectify-report)
  add_test(NAME targets_controller_and_report_without_bullet
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/no_bullet.sh ${CMAKE_BINARY_DIR}
      $<TARGET_FILE:rectify-controller> $<TARGET_FILE:rectify-report>)
  set_tests_properties(targets_controller_and_report_without_bullet PROPERTIES LABELS "package" TIMEOUT 60)
  add_test(NAME targets_build_without_the_simulator
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/without_sim.sh ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR}/without-sim
      -DCMAKE_PREFIX_PATH=${CMAKE_PREFIX_PATH} -DRECTIFY_VENV=${RECTIFY_VENV})
  set_tests_properties(targets_build_without_the_simulator PROPERTIES LABELS "package" TIMEOUT 900)
endif()
