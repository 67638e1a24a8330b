# Simulator library (C++17): the stand-in for the robot cell. Bullet arm,
# lap-joint workpiece, ray-cast laser seam sensor, the plant, the robot's own
# command limits, and the in-process loop; the controller side comes from
# rectify::control.
find_package(Bullet REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)

# Profile edge extraction (the seam from a laser profile's points): no
# Bullet, so that it is tested on synthetic profiles (tests/sim/test_profile_edge.cpp).
add_library(rectify_profile_edge STATIC src/profile_edge.cpp)
add_library(rectify::profile_edge ALIAS rectify_profile_edge)
target_include_directories(rectify_profile_edge PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rectify_profile_edge PUBLIC Eigen3::Eigen PRIVATE rectify_warnings)
target_include_directories(rectify_profile_edge PUBLIC ${PROJECT_SOURCE_DIR}/control/include)  # cell_params.hpp

file(GLOB rectify_sim_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
list(REMOVE_ITEM rectify_sim_sources ${CMAKE_CURRENT_SOURCE_DIR}/src/profile_edge.cpp)
add_library(rectify_sim STATIC ${rectify_sim_sources})
add_library(rectify::sim ALIAS rectify_sim)
target_include_directories(rectify_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(rectify_sim SYSTEM PUBLIC ${BULLET_INCLUDE_DIRS})
target_link_libraries(rectify_sim
  PUBLIC rectify::profile_edge rectify::control rectify::scenario rectify::records ${BULLET_LIBRARIES}
  PRIVATE rectify_warnings)

# Bare Bullet multibody step of the arm (µs per physics step, real-time factor).
if(RECTIFY_BUILD_APPS)
  find_package(CLI11 REQUIRED)
  add_executable(rectify-bullet-bench bench/bench_bullet_arm.cpp)
  target_include_directories(rectify-bullet-bench PRIVATE ${PROJECT_SOURCE_DIR}/apps)  # common/cli.hpp
  target_link_libraries(rectify-bullet-bench PRIVATE rectify::sim CLI11::CLI11 rectify_warnings)
  rectify_install_programs(rectify-bullet-bench)
endif()
