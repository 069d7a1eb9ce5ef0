cmake_minimum_required(VERSION 3.18)
# The version is pyproject.toml's, written there once.
file(STRINGS "${CMAKE_CURRENT_SOURCE_DIR}/pyproject.toml" PLUMESEEK_VERSION_LINE REGEX "^version = \"[0-9]+\\.[0-9]+\\.[0-9]+\"$")
string(REGEX REPLACE "^version = \"([0-9.]+)\"$" "\\1" PLUMESEEK_VERSION "${PLUMESEEK_VERSION_LINE}")
project(plumeseek VERSION ${PLUMESEEK_VERSION} LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

find_package(Eigen3 3.3 REQUIRED CONFIG)
include(GNUInstallDirs)

# Sanitizers for the library and everything built with it, e.g. -DPLUMESEEK_SANITIZE=address,undefined
# (make ctest-sanitize). A finding stops the program: nothing is recovered from.
set(PLUMESEEK_SANITIZE "" CACHE STRING "comma-separated -fsanitize= list for the library and its tests")
# The libFuzzer targets of tests/fuzz (make fuzz); clang only.
option(PLUMESEEK_FUZZ "build the libFuzzer targets (clang)" OFF)
if(PLUMESEEK_FUZZ AND NOT PLUMESEEK_SANITIZE)
  set(PLUMESEEK_SANITIZE address,undefined)
endif()
if(PLUMESEEK_SANITIZE)
  add_compile_options(-fsanitize=${PLUMESEEK_SANITIZE} -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=${PLUMESEEK_SANITIZE})
endif()
if(PLUMESEEK_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link)  # coverage feedback from the library too
endif()

if(SKBUILD)
  set(BUILD_SHARED_LIBS OFF)  # the Python module carries the library inside it
endif()
add_library(plume
  cpp/plume/src/config.cpp
  cpp/plume/src/grid.cpp
  cpp/plume/src/plume_model.cpp
  cpp/plume/src/puff_plume.cpp
  cpp/plume/src/env.cpp
  cpp/plume/src/vec_env.cpp
  cpp/plume/src/belief.cpp
  cpp/plume/src/randomization.cpp
  cpp/plume/src/policies.cpp
  cpp/plume/src/version.cpp
)
add_library(plumeseek::plume ALIAS plume)
# Shared or static (BUILD_SHARED_LIBS); either way only what plume/export.hpp marks is visible.
include(GenerateExportHeader)
generate_export_header(plume BASE_NAME PLUME EXPORT_MACRO_NAME PLUME_API EXPORT_FILE_NAME "${CMAKE_CURRENT_BINARY_DIR}/include/plume/export.hpp")
if(NOT BUILD_SHARED_LIBS)
  target_compile_definitions(plume PUBLIC PLUME_STATIC_DEFINE)
endif()
set_target_properties(plume PROPERTIES VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}
                                       CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
target_include_directories(plume PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/cpp/plume/include>
  $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(plume PUBLIC Eigen3::Eigen)
target_compile_options(plume PRIVATE -Wall -Wextra)
target_compile_definitions(plume PRIVATE PLUMESEEK_VERSION="${PROJECT_VERSION}")

if(SKBUILD)
  # pip install .: only the Python module.
  find_package(Python REQUIRED COMPONENTS Interpreter Development.Module)
  find_package(pybind11 3 REQUIRED CONFIG)
  pybind11_add_module(_core cpp/bindings/module.cpp)
  target_link_libraries(_core PRIVATE plume)
  install(TARGETS _core DESTINATION plumeseek)
elseif(PLUMESEEK_FUZZ)
  file(GLOB PLUME_FUZZ_SOURCES CONFIGURE_DEPENDS tests/fuzz/fuzz_*.cpp)
  foreach(source ${PLUME_FUZZ_SOURCES})
    get_filename_component(name ${source} NAME_WE)
    add_executable(${name} ${source})
    target_link_libraries(${name} PRIVATE plume)
    target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  endforeach()
else()
  # Plain CMake: the C++ library, its install rules and CMake package (find_package(plumeseek)),
  # and its GoogleTest suite.
  install(TARGETS plume EXPORT plumeseekTargets
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
          RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  install(DIRECTORY cpp/plume/include/plume "${CMAKE_CURRENT_BINARY_DIR}/include/plume" DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  set(PLUMESEEK_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/plumeseek)
  install(EXPORT plumeseekTargets NAMESPACE plumeseek:: DESTINATION ${PLUMESEEK_CMAKE_DIR})
  include(CMakePackageConfigHelpers)
  configure_package_config_file(cmake/plumeseekConfig.cmake.in "${CMAKE_CURRENT_BINARY_DIR}/plumeseekConfig.cmake"
                                INSTALL_DESTINATION ${PLUMESEEK_CMAKE_DIR})
  write_basic_package_version_file("${CMAKE_CURRENT_BINARY_DIR}/plumeseekConfigVersion.cmake" COMPATIBILITY SameMinorVersion)
  install(FILES "${CMAKE_CURRENT_BINARY_DIR}/plumeseekConfig.cmake" "${CMAKE_CURRENT_BINARY_DIR}/plumeseekConfigVersion.cmake"
          DESTINATION ${PLUMESEEK_CMAKE_DIR})
  include(CTest)
  if(BUILD_TESTING)
    find_package(GTest REQUIRED)
    file(GLOB PLUME_TEST_SOURCES CONFIGURE_DEPENDS tests/cpp/*.cpp)
    add_executable(plume_tests ${PLUME_TEST_SOURCES})
    target_link_libraries(plume_tests PRIVATE plume GTest::gtest GTest::gtest_main)
    include(GoogleTest)
    gtest_discover_tests(plume_tests)
  endif()
endif()
