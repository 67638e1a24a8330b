# The record of a run and its summary (rectify-run, rectify-sim and
# rectify-report share it); standard library only.
add_library(rectify_records STATIC src/records.cpp)
add_library(rectify::records ALIAS rectify_records)
target_include_directories(rectify_records PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rectify_records PRIVATE rectify_warnings)
