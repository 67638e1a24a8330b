# Multi-process tests (label: mp): rectify-sim and rectify-controller as real
# processes over LCM, inside network namespaces each test makes itself
# (mp_harness.py: `unshare --net`, loopback up, 224.0.0.0/4 routed to lo,
# ttl=0; for two hosts a second namespace joined by a veth pair, ttl=1).
# No packet leaves the test's namespaces. Where namespaces are not
# permitted the tests skip (exit 77). `mp_tests.py --list` prints what each
# asserts; run one by hand with
#   .venv/bin/python tests/mp/mp_tests.py --build build mp_two_hosts
#
#   mp_lockstep_matches_in_process  lockstep over LCM == rectify-run, every summary value and CSV row
#   mp_bridge_seam_model_matches_in_process  the same with the seam model, 35 mm ahead (path distance streamed)
#   mp_two_hosts                    sim | veth | controller, ttl=1: same result; ttl=0 does not cross
#   mp_logger_records_everything    lcm-logger log: seq contiguous from 0 on every channel, counts
#                                   equal what rectify-sim published, one command per tick
#   mp_fault_sensor_stop            TRACKING -> STALE -> RAMP_OUT -> LOST, integral frozen, smooth fade
#   mp_fault_drop_seam              20 % seam drops: no rejections, RMS within the stated bounds
#   mp_fault_duplicate_reorder      duplicates counted and exact no-ops; reordering counted as the log implies
#   mp_fault_inject_invalid         NaN seam sample and n = 5 joint state injected: rejected, counted, no effect
#   mp_fault_controller_restart     real time: SIGKILL the controller, sim holds; restart resumes, no jump
if(NOT (TARGET rectify-sim AND TARGET rectify-controller AND TARGET rectify-run))
  message(STATUS "rectify: multi-process tests not registered (rectify-sim/-controller/-run not built)")
  return()
endif()
if(NOT RECTIFY_VENV OR NOT EXISTS "${RECTIFY_VENV}/bin/python")
  message(WARNING "rectify: RECTIFY_VENV not set (or has no bin/python): the multi-process tests (label mp) "
                  "are not registered. Configure with -DRECTIFY_VENV=<repo>/.venv.")
  return()
endif()

set(mp_script ${CMAKE_CURRENT_SOURCE_DIR}/mp_tests.py)
set(mp_tests
  mp_lockstep_matches_in_process
  mp_bridge_matches_in_process
  mp_bridge_seam_model_matches_in_process
  mp_two_hosts
  mp_logger_records_everything
  mp_fault_sensor_stop
  mp_fault_drop_seam
  mp_fault_duplicate_reorder
  mp_fault_inject_invalid
  mp_fault_controller_restart
  mp_loop_socket_matches_in_process
  mp_loop_socket_controller_restart)
# Safety cases (issue 9): stray, forged and malformed messages, pauses and restarts (mp_safety.py).
set(mp_safety_tests
  mp_safety_stray_first_state
  mp_safety_duplicated_states
  mp_safety_forged_states
  mp_safety_params
  mp_safety_malformed
  mp_safety_flood
  mp_safety_controller_pause
  mp_safety_sim_restart
  mp_safety_sim_guard
  mp_safety_realtime_flags
  mp_safety_link_down
  mp_safety_commands_lost
  mp_safety_params_survive_takeover
  mp_safety_second_controller
  mp_safety_two_controllers_at_once
  mp_safety_stalling_controller
  mp_safety_clock_step
  mp_safety_second_sensor
  mp_safety_sensor_replaced
  mp_safety_refused_states
  mp_safety_path_distance_jumps
  mp_safety_tick_rate)
foreach(t IN LISTS mp_tests mp_safety_tests)
  set(script ${mp_script})
  if(t MATCHES "^mp_safety_")
    set(script ${CMAKE_CURRENT_SOURCE_DIR}/mp_safety.py)
  endif()
  add_test(NAME ${t}
    COMMAND ${RECTIFY_VENV}/bin/python ${script} ${t}
      --sim $<TARGET_FILE:rectify-sim>
      --controller $<TARGET_FILE:rectify-controller>
      --run $<TARGET_FILE:rectify-run>
      --python-dir ${RECTIFY_LCM_PYTHON_DIR}
      --workdir ${CMAKE_CURRENT_BINARY_DIR}/${t})
  set_tests_properties(${t} PROPERTIES
    LABELS mp
    TIMEOUT 120
    SKIP_RETURN_CODE 77
    ENVIRONMENT "PYTHONNOUSERSITE=1;PYTHONDONTWRITEBYTECODE=1")
endforeach()
# Not in parallel with other tests: mp_fault_controller_restart is paced by the wall clock, and
# mp_logger_records_everything records a lockstep run (~17000 messages/s) with lcm-logger, which
# silently loses messages when it falls a few milliseconds behind (mp_harness.py, Logger). The
# other tests record with the harness's own unlimited-queue Recorder and may run alongside anything.
set_tests_properties(mp_logger_records_everything mp_fault_controller_restart mp_loop_socket_controller_restart
  mp_safety_controller_pause
  mp_safety_sim_restart mp_safety_sim_guard mp_safety_realtime_flags mp_safety_link_down
  mp_safety_commands_lost mp_safety_params_survive_takeover mp_safety_second_controller
  mp_safety_two_controllers_at_once mp_safety_stalling_controller mp_safety_clock_step PROPERTIES RUN_SERIAL TRUE)
