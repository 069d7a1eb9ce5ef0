# The robot loop against the installed C++ package:
#   cmake -S examples/cpp -B build/robot_loop -DCMAKE_PREFIX_PATH=/opt/plumeseek && cmake --build build/robot_loop
#   build/robot_loop/robot_loop examples/robot_log.txt
cmake_minimum_required(VERSION 3.18)
project(plumeseek_robot_loop LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(plumeseek 0.1 CONFIG REQUIRED)
add_executable(robot_loop robot_loop.cpp)
target_link_libraries(robot_loop PRIVATE plumeseek::plume)
