# The examples, built against an installed rectify (what an integrator does):
#   cmake -S examples -B build-examples -DCMAKE_PREFIX_PATH=<prefix> && cmake --build build-examples
cmake_minimum_required(VERSION 3.16)
project(rectify_examples LANGUAGES C)

find_package(rectify 0.4 REQUIRED)
find_package(Threads REQUIRED)

add_executable(01_sensor_thread 01_sensor_thread/main.c)
set_target_properties(01_sensor_thread PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_compile_options(01_sensor_thread PRIVATE -Wall -Wextra -pedantic)
target_link_libraries(01_sensor_thread PRIVATE rectify::rectify Threads::Threads m)
