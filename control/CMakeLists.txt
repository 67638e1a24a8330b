# The controller side of a cell, what faces a real robot (no simulator, no
# transport): URDF chain kinematics and inverse kinematics (urdfdom, Eigen),
# the taught path and its playback, the controller core around librectify,
# which joint states to trust, and the settings they are made from.
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(urdfdom REQUIRED)

add_library(rectify_control STATIC
  src/controller_core.cpp
  src/kinematics.cpp
  src/program.cpp
  src/robot_link.cpp
  src/seam.cpp
  src/settings.cpp)
add_library(rectify::control ALIAS rectify_control)
target_include_directories(rectify_control PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rectify_control
  PUBLIC rectify::rectify_static Eigen3::Eigen urdfdom::urdfdom_model
  PRIVATE rectify_warnings)
set_target_properties(rectify_control PROPERTIES POSITION_INDEPENDENT_CODE ON)
