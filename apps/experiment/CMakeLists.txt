# rectify-experiment: the paper's grid in one process (docs/method.md §11), with
# tables, CSVs and plots. The plot script is found as a data file
# (apps/experiment/plot_experiment.py under $RECTIFY_DATA_DIR,
# <prefix>/share/rectify or the source tree) and run with $RECTIFY_PYTHON, the
# venv's Python or python3 (common/plots.hpp).
if(NOT TARGET rectify_sim)
  return()
endif()
find_package(Threads REQUIRED)

# The rules (plan, paper values, statistics, fit, checks), unit-tested apart from the CLI.
add_library(rectify_experiment_core STATIC experiment.cpp)
target_include_directories(rectify_experiment_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(rectify_experiment_core PUBLIC rectify::sim PRIVATE rectify_warnings)

# The program: its command line (options), one run in process or over LCM
# (runner), the worker pool (batch), the tables, text and files (report).
add_executable(rectify-experiment rectify_experiment.cpp options.cpp runner.cpp batch.cpp report.cpp)
target_link_libraries(rectify-experiment PRIVATE rectify_experiment_core rectify_cli Threads::Threads
                      rectify_warnings)
target_compile_definitions(rectify-experiment PRIVATE RECTIFY_VENV_DIR="${RECTIFY_VENV}")
rectify_install_programs(rectify-experiment)
install(PROGRAMS plot_experiment.py DESTINATION ${RECTIFY_INSTALL_DATADIR}/apps/experiment)
# --lcm: rectify-sim and rectify-controller beside the running executable (an
# install's bin/), else these, the build tree's.
if(TARGET rectify-sim AND TARGET rectify-controller)
  target_compile_definitions(rectify-experiment PRIVATE
    RECTIFY_SIM_EXE="$<TARGET_FILE:rectify-sim>" RECTIFY_CONTROLLER_EXE="$<TARGET_FILE:rectify-controller>")
  add_dependencies(rectify-experiment rectify-sim rectify-controller)
endif()
