# rectify-experiment: the paper's grid in one process (docs/method.md §11), with
# tables, CSVs and plots. The plot script runs with the project venv's Python.
if(NOT TARGET rectify_sim)
  return()
endif()
find_package(Threads REQUIRED)

# The rules (plan, paper values, statistics, fit, checks), unit-tested apart from the CLI.
add_library(rectify_experiment_core STATIC experiment.cpp)
target_include_directories(rectify_experiment_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(rectify_experiment_core PUBLIC rectify::sim PRIVATE rectify_warnings)

if(RECTIFY_VENV)
  set(RECTIFY_EXPERIMENT_PYTHON "${RECTIFY_VENV}/bin/python")
else()
  set(RECTIFY_EXPERIMENT_PYTHON "python3")
endif()

add_executable(rectify-experiment rectify_experiment.cpp)
target_link_libraries(rectify-experiment PRIVATE rectify_experiment_core rectify_cli Threads::Threads
                      rectify_warnings)
target_compile_definitions(rectify-experiment PRIVATE
  RECTIFY_EXPERIMENT_PYTHON="${RECTIFY_EXPERIMENT_PYTHON}"
  RECTIFY_EXPERIMENT_PLOT_SCRIPT="${CMAKE_CURRENT_SOURCE_DIR}/plot_experiment.py")
install(TARGETS rectify-experiment RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
if(TARGET rectify-sim AND TARGET rectify-controller)
  target_compile_definitions(rectify-experiment PRIVATE
    RECTIFY_SIM_EXE="$<TARGET_FILE:rectify-sim>" RECTIFY_CONTROLLER_EXE="$<TARGET_FILE:rectify-controller>")
  add_dependencies(rectify-experiment rectify-sim rectify-controller)
endif()
