# An outside project that uses the installed omnipolar CMake package.
cmake_minimum_required(VERSION 3.25)
project(omnipolar_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(omnipolar 0.1 REQUIRED)
add_executable(consumer main.cc)
target_link_libraries(consumer PRIVATE omnipolar::geometry)
