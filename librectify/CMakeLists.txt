# librectify: C99, libm only, no heap. Built as shared (rectify::rectify) and
# static (rectify::rectify_static) from the same sources.
include(GenerateExportHeader)
include(CMakePackageConfigHelpers)

# While the major version is 0 every minor release may break the ABI (the
# package version file says SameMinorVersion): the soname carries both,
# librectify.so.0.4 for 0.4.x.
set(RECTIFY_SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})
set(rectify_sources
  src/api.c src/config.c src/measure.c src/pi.c src/predict.c src/fade.c src/limits.c src/resume.c src/step.c
  src/dls.c src/seam.c)
set(rectify_gen_include ${CMAKE_CURRENT_BINARY_DIR}/include)

configure_file(cmake/version.h.in ${rectify_gen_include}/rectify/version.h @ONLY)

find_library(RECTIFY_LIBM m)

add_library(rectify SHARED ${rectify_sources})
add_library(rectify_static STATIC ${rectify_sources})
add_library(rectify::rectify ALIAS rectify)
add_library(rectify::rectify_static ALIAS rectify_static)

generate_export_header(rectify
  BASE_NAME RECTIFY
  EXPORT_FILE_NAME ${rectify_gen_include}/rectify/rectify_export.h)

foreach(t rectify rectify_static)
  target_include_directories(${t} PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    $<BUILD_INTERFACE:${rectify_gen_include}>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  set_target_properties(${t} PROPERTIES
    C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF
    C_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON
    POSITION_INDEPENDENT_CODE ON)
  target_link_libraries(${t} PRIVATE $<BUILD_INTERFACE:rectify_warnings>)
  if(RECTIFY_LIBM)
    target_link_libraries(${t} PRIVATE m)
  endif()
endforeach()
set_target_properties(rectify PROPERTIES VERSION ${PROJECT_VERSION} SOVERSION ${RECTIFY_SOVERSION})
set_target_properties(rectify_static PROPERTIES OUTPUT_NAME rectify)
target_compile_definitions(rectify_static PUBLIC RECTIFY_STATIC_DEFINE)
# The static archive needs libm at the consumer's link.
if(RECTIFY_LIBM)
  set_property(TARGET rectify_static APPEND PROPERTY INTERFACE_LINK_LIBRARIES m)
endif()

# ---- install: headers, libraries, CMake package, pkg-config ----
install(TARGETS rectify rectify_static EXPORT rectifyTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
  INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY include/rectify DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(FILES ${rectify_gen_include}/rectify/rectify_export.h ${rectify_gen_include}/rectify/version.h
  DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/rectify)

set(rectify_cmake_dir ${CMAKE_INSTALL_LIBDIR}/cmake/rectify)
install(EXPORT rectifyTargets NAMESPACE rectify:: DESTINATION ${rectify_cmake_dir})
configure_package_config_file(cmake/rectifyConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/rectifyConfig.cmake INSTALL_DESTINATION ${rectify_cmake_dir})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/rectifyConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/rectifyConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/rectifyConfigVersion.cmake
  DESTINATION ${rectify_cmake_dir})

# pkg-config: prefix=${pcfiledir}/../.. (relocatable) unless a directory was set absolute.
set(RECTIFY_PC_LIBDIR "\${prefix}/${CMAKE_INSTALL_LIBDIR}")
set(RECTIFY_PC_INCLUDEDIR "\${prefix}/${CMAKE_INSTALL_INCLUDEDIR}")
if(IS_ABSOLUTE "${CMAKE_INSTALL_LIBDIR}")
  set(RECTIFY_PC_PREFIX "${CMAKE_INSTALL_PREFIX}")
  set(RECTIFY_PC_LIBDIR "${CMAKE_INSTALL_LIBDIR}")
else()
  file(RELATIVE_PATH _pc_up "/_/${CMAKE_INSTALL_LIBDIR}/pkgconfig" "/_")
  string(REGEX REPLACE "/$" "" _pc_up "${_pc_up}")
  set(RECTIFY_PC_PREFIX "\${pcfiledir}/${_pc_up}")
endif()
if(IS_ABSOLUTE "${CMAKE_INSTALL_INCLUDEDIR}")
  set(RECTIFY_PC_INCLUDEDIR "${CMAKE_INSTALL_INCLUDEDIR}")
endif()
configure_file(cmake/rectify.pc.in ${CMAKE_CURRENT_BINARY_DIR}/rectify.pc @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/rectify.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
