# A downstream project that knows plumeseek only as an installed CMake package
# (make cpp-package installs it into a fresh prefix, then builds and runs this).
cmake_minimum_required(VERSION 3.18)
project(plumeseek_downstream LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(plumeseek 0.1 CONFIG REQUIRED)
add_executable(downstream main.cpp)
target_link_libraries(downstream PRIVATE plumeseek::plume)
