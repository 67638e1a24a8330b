# Simulator library (C++17): URDF kinematics (urdfdom + Eigen), Bullet arm,
# lap-joint workpiece, ray-cast laser seam sensor, in-process loop.
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Bullet REQUIRED)
find_package(urdfdom REQUIRED)
find_package(tomlplusplus QUIET)
if(NOT tomlplusplus_FOUND)
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(TOMLPP REQUIRED IMPORTED_TARGET tomlplusplus)
  add_library(tomlplusplus::tomlplusplus ALIAS PkgConfig::TOMLPP)
endif()

file(GLOB rectify_sim_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(rectify_sim STATIC ${rectify_sim_sources})
add_library(rectify::sim ALIAS rectify_sim)
target_include_directories(rectify_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(rectify_sim SYSTEM PUBLIC ${BULLET_INCLUDE_DIRS})
target_link_libraries(rectify_sim
  PUBLIC rectify::rectify_static Eigen3::Eigen urdfdom::urdfdom_model ${BULLET_LIBRARIES}
         tomlplusplus::tomlplusplus
  PRIVATE rectify_warnings)
target_compile_definitions(rectify_sim PUBLIC RECTIFY_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# Bare Bullet multibody step of the arm (µs per physics step, real-time factor).
if(RECTIFY_BUILD_APPS)
  find_package(CLI11 REQUIRED)
  add_executable(rectify-bullet-bench bench/bench_bullet_arm.cpp)
  target_include_directories(rectify-bullet-bench PRIVATE ${PROJECT_SOURCE_DIR}/apps)  # common/cli.hpp
  target_link_libraries(rectify-bullet-bench PRIVATE rectify::sim CLI11::CLI11 rectify_warnings)
endif()
