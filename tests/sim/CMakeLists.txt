# One GoogleTest executable per tests/sim/test_*.cpp, linked against the simulator.
file(GLOB sim_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(src ${sim_tests})
  get_filename_component(name ${src} NAME_WE)
  rectify_add_gtest(sim_${name} ${src} LIBS rectify::sim LABELS sim)
endforeach()
