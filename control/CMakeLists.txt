# Controller-side pieces that face the robot (no simulator, no transport):
# which joint states to trust.
add_library(rectify_control STATIC src/robot_link.cpp)
add_library(rectify::control ALIAS rectify_control)
target_include_directories(rectify_control PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rectify_control PRIVATE rectify_warnings)
set_target_properties(rectify_control PROPERTIES POSITION_INDEPENDENT_CODE ON)
