# One GoogleTest executable per tests/sim/test_*.cpp, linked against the simulator.
file(GLOB sim_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
# The profile edge extraction alone, without Bullet.
list(REMOVE_ITEM sim_tests ${CMAKE_CURRENT_SOURCE_DIR}/test_profile_edge.cpp)
rectify_add_gtest(sim_test_profile_edge test_profile_edge.cpp LIBS rectify::profile_edge LABELS sim unit)
foreach(src ${sim_tests})
  get_filename_component(name ${src} NAME_WE)
  rectify_add_gtest(sim_${name} ${src} LIBS rectify::sim LABELS sim)
endforeach()
