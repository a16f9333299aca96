# The arm64 check's cross build (scripts/cross_check_arm64.sh): the parts of omnipolar that need
# nothing beyond Eigen and the C++ runtime, built for aarch64 with their gtests, which run under
# qemu-aarch64:
#   - omnipolar::geometry (its own CMakeLists.txt, so a file added there is built here too);
#   - the capture core and sim:// with the renderer (capture/CMakeLists.txt stops before the
#     parts that need OpenCV);
#   - the matcher's descriptor kernels (pipeline/descriptor_distance.cc, which needs no OpenCV;
#     the rest of pipeline/ does, and is only syntax-checked).
# Written for this check; not part of the installed build.
cmake_minimum_required(VERSION 3.25)
project(omnipolar_arm64_check LANGUAGES CXX)
get_filename_component(repo "${CMAKE_CURRENT_LIST_DIR}/../.." ABSOLUTE)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
# omnipolar_add_library puts the include root at PROJECT_SOURCE_DIR: the repository's top.
set(PROJECT_SOURCE_DIR ${repo})
list(APPEND CMAKE_MODULE_PATH ${repo}/cmake)
include(OmnipolarHelpers)

set(BUILD_TESTING ON)
enable_testing()
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)
# GoogleTest from source (Debian's libgtest-dev ships it in /usr/src/googletest).
set(BUILD_GMOCK OFF CACHE BOOL "" FORCE)
set(INSTALL_GTEST OFF CACHE BOOL "" FORCE)
# Its CMakeLists defines the GTest::gtest and GTest::gtest_main targets the tests link.
add_subdirectory(${GTEST_SOURCE_DIR} googletest EXCLUDE_FROM_ALL)
include(GoogleTest)

foreach(backend ARAVIS V4L2 LIBCAMERA)
  set(OMNIPOLAR_WITH_${backend} OFF)
endforeach()
add_subdirectory(${repo}/geometry geometry)
add_subdirectory(${repo}/capture capture)

omnipolar_add_library(descriptor_distance
  SOURCES ${repo}/pipeline/descriptor_distance.cc
  HEADERS ${repo}/pipeline/descriptor_distance.h
  DEPS omnipolar::geometry)
omnipolar_add_test(descriptor_distance_test
  SOURCES ${repo}/pipeline/descriptor_distance_test.cc
  DEPS omnipolar::descriptor_distance)
