cmake_minimum_required(VERSION 3.18)
project(plumeseek LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

find_package(Eigen3 3.3 REQUIRED CONFIG)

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

add_library(plume STATIC
  cpp/plume/src/config.cpp
  cpp/plume/src/grid.cpp
  cpp/plume/src/plume_model.cpp
  cpp/plume/src/env.cpp
  cpp/plume/src/vec_env.cpp
  cpp/plume/src/policies.cpp
)
target_include_directories(plume PUBLIC cpp/plume/include)
target_link_libraries(plume PUBLIC Eigen3::Eigen)
target_compile_options(plume PRIVATE -Wall -Wextra)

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
  # Plain CMake: the C++ library and its GoogleTest suite.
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
